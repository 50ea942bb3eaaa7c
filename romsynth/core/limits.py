"""Resource limits: run a command in a child process with a time and a memory limit.

sympy and C solvers do not always return to Python in time, and a pathological problem
file can make even the loader slow or large, so every command that reads a problem
(``inspect``, ``certify``, ``verify``, ``emit``, ``simulate``, ``report``) runs its whole
body, loading included, in a forked child (the *worker*): the parent waits at most
``timeout`` seconds, the worker runs under ``RLIMIT_AS`` of ``memory_mb``. Exceeding
either gives exit code 3 with the stage that ran out (the worker reports each stage to the
parent through a pipe, :func:`report_stage`), never a hang.

The worker's output reaches the user unchanged: it inherits the parent's stdout and
stderr file descriptors; when a stream has no file descriptor (a ``StringIO``, pytest's
``capsys``), the worker forwards what it writes through the pipe and the parent writes it.

The worker never outlives its parent: on Linux it asks the kernel for ``SIGKILL`` when the
parent dies (``prctl(PR_SET_PDEATHSIG)``, re-checking ``getppid()`` to close the race with
a parent that died first), and so does every process it forks; a watcher thread ends it as
soon as its pipe from the parent closes; and :func:`exit_if_orphaned` (called right before
an output folder is swapped in) re-checks that the parent is alive.

A failure of resources is exit 3 with one sentence naming the stage, never a traceback:
a ``MemoryError`` or an allocation failure (:func:`failure_sentence`), a worker killed by a
signal (a C library that aborts when it cannot allocate), a full disk (``ENOSPC``), a file
size limit (``SIGXFSZ`` is ignored in the worker, so ``RLIMIT_FSIZE`` gives ``EFBIG``), an
``OverflowError`` or a ``FloatingPointError``.

Every error line the parent says (a limit, a killed worker, an interrupt) goes through
``run_limited``'s ``say`` (default: stderr), so that a caller can say it otherwise (the
CLI's ``--json``: one JSON object on stdout).

A killed worker's staging folder is removed at once (and would otherwise be removed by the
next run, see :mod:`romsynth.core.output`). SIGINT and SIGTERM in the parent stop the worker
the same way: the previous output folder stays as it was.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import io
import multiprocessing
import multiprocessing.connection
import os
import resource
import select
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from romsynth.core.errors import EXIT_BAD_INPUT, EXIT_INTERNAL

__all__ = [
    "run_limited",
    "report_stage",
    "current_stage",
    "note_output_parent",
    "parent_alive",
    "exit_if_orphaned",
    "failure_sentence",
    "in_worker",
]

_PR_SET_PDEATHSIG = 1

# Native libraries whose load-time constructor can retry an allocation forever under
# RLIMIT_AS (OpenBLAS before 0.3.30, OpenMathLib/OpenBLAS#5289: numpy's, scipy's and SCS's
# copies): with a memory limit they are loaded in the parent, before the fork, so a small
# --memory fails fast with MemoryError instead of hanging until --timeout. Code, not input.
PRELOAD = ("numpy", "scipy.linalg", "scs")

# the current stage of this process (the parent's copy is updated from the worker's reports)
_stage = "start"
# set in the worker only
_worker: _Worker | None = None


class _Worker:
    """The worker's side: the pipe to the parent and the parent's identity."""

    def __init__(self, conn, parent_pid: int, alive_fd: int, memory_mb: int | None) -> None:
        self.conn = conn
        self.parent_pid = parent_pid
        self.alive_fd = alive_fd
        self.memory_mb = memory_mb
        self.lock = threading.Lock()

    def send(self, message: tuple[str, str]) -> None:
        with self.lock, contextlib.suppress(OSError, ValueError):  # the parent may be gone
            self.conn.send(message)


# ----------------------------------------------------------------------- worker API
def report_stage(stage: str) -> None:
    """Record the stage this process is in (sent to the parent when in a worker)."""
    global _stage
    _stage = stage
    if _worker is not None:
        _worker.send(("stage", stage))


def current_stage() -> str:
    """The last stage reported by :func:`report_stage` in this process."""
    return _stage


def note_output_parent(path: str | Path) -> None:
    """Tell the parent the folder where this worker's staging folders live.

    The parent removes this worker's staging folders there when it kills the worker
    (time limit, SIGINT) or when the worker dies by a signal."""
    if _worker is not None:
        _worker.send(("staging", str(Path(path).resolve())))


def in_worker() -> bool:
    """Is this process a worker started by :func:`run_limited`?"""
    return _worker is not None


def parent_alive() -> bool:
    """False when this is a worker whose parent has died (always True outside a worker).

    Meant to be called right before an irreversible step such as the output folder swap
    (:func:`exit_if_orphaned` does that and ends the worker)."""
    if _worker is None:
        return True
    if os.getppid() != _worker.parent_pid:
        return False
    try:  # the parent never writes to this pipe: readable means end of file, it is gone
        readable, _, _ = select.select([_worker.alive_fd], [], [], 0)
    except (OSError, ValueError):
        return False
    return not readable


def exit_if_orphaned() -> None:
    """End this worker at once (exit 3) when its parent is gone: nothing more is written."""
    if not parent_alive():
        os._exit(EXIT_INTERNAL)


def failure_sentence(exc: BaseException, memory_mb: int | None = None) -> str | None:
    """One sentence for a failure of resources or arithmetic, naming the stage; else None.

    Covers MemoryError (and allocation failures reported as OSError / ImportError), a full
    disk or quota, a file-size limit, OverflowError and FloatingPointError."""
    if memory_mb is None and _worker is not None:
        memory_mb = _worker.memory_mb
    limit = f"--memory {memory_mb} MB" if memory_mb else "no --memory limit"
    stage = _stage
    detail = _one_line(exc)
    if isinstance(exc, MemoryError) or _is_allocation_failure(exc, bool(memory_mb)):
        return f"romsynth: error: the run ran out of memory in stage: {stage} ({limit})"
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        what = "the disk is full" if exc.errno == errno.ENOSPC else "the disk quota is exceeded"
        return f"romsynth: error: {what} in stage: {stage} ({detail})"
    if isinstance(exc, OSError) and exc.errno == errno.EFBIG:
        return f"romsynth: error: a file exceeded the file size limit in stage: {stage} ({detail})"
    if isinstance(exc, OverflowError):
        return f"romsynth: error: a number overflowed in stage: {stage} ({detail})"
    if isinstance(exc, FloatingPointError):
        return f"romsynth: error: a floating-point error in stage: {stage} ({detail})"
    return None


def _is_allocation_failure(exc: BaseException, limited: bool = False) -> bool:
    if isinstance(exc, OSError) and exc.errno == errno.ENOMEM:
        return True
    if limited and isinstance(exc, SystemError) and "without setting an exception" in str(exc):
        # under an address-space limit CPython's compiler can fail an allocation without
        # raising MemoryError (seen while importing a module at --memory 50)
        return True
    if isinstance(exc, ImportError | OSError):  # a shared library that cannot be mapped
        text = str(exc).lower()
        return "failed to map segment" in text or "cannot allocate memory" in text
    cause = exc.__cause__ or exc.__context__
    return isinstance(cause, MemoryError)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    if len(text) > 200:
        text = text[:197] + "..."
    return text or type(exc).__name__


# ---------------------------------------------------------------------------- worker
class _Forward(io.TextIOBase):
    """A text stream that sends what is written to the parent (which writes it)."""

    def __init__(self, worker: _Worker, name: str, encoding: str | None) -> None:
        self._worker = worker
        self._name = name
        self._encoding = encoding or "utf-8"

    @property
    def encoding(self) -> str:  # type: ignore[override]
        return self._encoding

    def writable(self) -> bool:
        return True

    def isatty(self) -> bool:
        return False

    def write(self, text: str) -> int:
        if text:
            self._worker.send((self._name, str(text)))
        return len(text)


def _has_fd(stream) -> bool:  # noqa: ANN001
    try:
        stream.fileno()
    except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
        return False
    return True


def _die_with_parent(parent_pid: int) -> None:
    """Linux: SIGKILL this process when its parent dies; exit now if it already has."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError, MemoryError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before the request took effect
        os._exit(EXIT_INTERNAL)


def _before_fork() -> None:  # os.register_at_fork in the worker: who is forking
    global _forking_pid
    _forking_pid = os.getpid()


def _forked_by_worker() -> None:  # ... and the forked process dies with its parent too
    _die_with_parent(_forking_pid)


_forking_pid = 0


def _watch(alive_fd: int) -> None:
    """Block until the pipe from the parent closes (the parent died); then end at once."""
    while True:
        try:
            data = os.read(alive_fd, 1)
        except InterruptedError:
            continue
        except OSError:
            data = b""
        if not data:
            os._exit(EXIT_INTERNAL)


def _child(
    body: Callable[[Callable[[str], None]], int],
    conn,  # noqa: ANN001
    memory_mb: int | None,
    parent_pid: int,
    alive_r: int,
    alive_w: int,
    say: Say | None = None,
) -> None:
    global _worker
    say = say or _say
    _die_with_parent(parent_pid)
    os.close(alive_w)
    os.register_at_fork(before=_before_fork, after_in_child=_forked_by_worker)
    # the parent decides about SIGINT (it kills the worker); SIGTERM ends the worker;
    # RLIMIT_FSIZE gives EFBIG instead of killing the process
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "SIGXFSZ"):
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    _worker = _Worker(conn, parent_pid, alive_r, memory_mb)
    threading.Thread(target=_watch, args=(alive_r,), daemon=True, name="parent-watch").start()
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if not _has_fd(stream):
            setattr(sys, name, _Forward(_worker, name, getattr(stream, "encoding", None)))
    code = EXIT_INTERNAL
    try:
        if memory_mb:
            limit = memory_mb * 1024 * 1024
            _soft, hard = resource.getrlimit(resource.RLIMIT_AS)
            if hard != resource.RLIM_INFINITY:
                limit = min(limit, hard)
            resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
        code = body(report_stage)
    except BrokenPipeError:  # the reader of our output went away (e.g. "| head")
        os._exit(0)
    except SystemExit as exc:
        if isinstance(exc.code, str):
            say(exc.code, EXIT_BAD_INPUT)
            code = EXIT_BAD_INPUT
        else:
            code = int(exc.code or 0)
    except BaseException as exc:  # noqa: BLE001  (a worker ends with an exit code)
        say(
            failure_sentence(exc, memory_mb)
            or f"romsynth: internal error in stage: {_stage} ({type(exc).__name__}: "
            f"{_one_line(exc)})",
            EXIT_INTERNAL,
        )
        code = EXIT_INTERNAL
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except BrokenPipeError:
            os._exit(0 if stream is sys.stdout else int(code))
        except (OSError, ValueError):
            pass
    os._exit(int(code))


def _say(line: str, code: int = EXIT_INTERNAL) -> None:  # noqa: ARG001 - the Say signature
    """The default way an error line is said: on stderr (``run_limited``'s ``say``)."""
    with contextlib.suppress(OSError, ValueError):
        print(line, file=sys.stderr)


#: how run_limited says an error: (the line, the exit code it ends with); the CLI's --json
#: turns it into one JSON object on stdout
Say = Callable[[str, int], None]


# ---------------------------------------------------------------------------- parent
def run_limited(
    body: Callable[[Callable[[str], None]], int],
    *,
    timeout: float | None,
    memory_mb: int | None,
    staging_parent: Path | None = None,
    say: Say | None = None,
) -> int:
    """Run ``body(report_stage)`` in a forked worker; return its exit code (3 on a limit).

    ``timeout`` in seconds and ``memory_mb`` in MB; 0 or None: no such limit. ``say``
    reports an error line (a limit, a killed worker, an interrupt) with its exit code;
    default: the line on stderr."""
    global _stage
    say = say or _say
    if memory_mb:
        _preload()
    ctx = multiprocessing.get_context("fork")
    parent_conn, child_conn = ctx.Pipe(duplex=False)
    alive_r, alive_w = os.pipe()
    child = ctx.Process(
        target=_child,
        args=(body, child_conn, memory_mb, os.getpid(), alive_r, alive_w, say),
        daemon=False,
    )
    _stage = "start"
    staging = {staging_parent.resolve()} if staging_parent is not None else set()
    in_main = threading.current_thread() is threading.main_thread()
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)} if in_main else {}

    def stop(signum, _frame):  # noqa: ANN001
        raise KeyboardInterrupt

    try:
        for s in previous:
            signal.signal(s, stop)
        try:
            child.start()
        finally:
            child_conn.close()
            os.close(alive_r)
        return _wait(child, parent_conn, (timeout, memory_mb), staging, say)
    except KeyboardInterrupt:
        _kill(child, staging)
        say(f"romsynth: interrupted in stage: {_stage}; nothing was written", EXIT_INTERNAL)
        return EXIT_INTERNAL
    except BaseException:  # e.g. the caller's own alarm: never leave the worker behind
        _kill(child, staging)
        raise
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        os.close(alive_w)  # the worker's watcher sees end of file (if it still runs)
        parent_conn.close()


def _preload() -> None:
    import importlib

    for name in PRELOAD:
        with contextlib.suppress(ImportError):
            importlib.import_module(name)


def _wait(child, conn, limits, staging: set[Path], say: Say) -> int:  # noqa: ANN001
    timeout, memory_mb = limits
    deadline = time.monotonic() + timeout if timeout else None
    open_conn = True
    while True:
        waiting = [child.sentinel] + ([conn] if open_conn else [])
        remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
        ready = multiprocessing.connection.wait(waiting, timeout=remaining)
        if conn in ready:
            open_conn = _receive(conn, staging)
        if child.sentinel in ready:
            while open_conn and conn.poll(0):  # what the worker sent before it ended
                open_conn = _receive(conn, staging)
            break
        if deadline is not None and time.monotonic() >= deadline:
            _kill(child, staging)
            while open_conn and conn.poll(0):  # what the worker wrote before it was stopped
                open_conn = _receive(conn, staging)
            say(
                f"romsynth: error: time limit of {timeout:g} s exceeded in stage: {_stage}",
                EXIT_INTERNAL,
            )
            return EXIT_INTERNAL
    child.join()
    code = child.exitcode
    if code is not None and code < 0:
        _clean(child.pid, staging)
        say(_signal_sentence(-code, memory_mb), EXIT_INTERNAL)
        return EXIT_INTERNAL
    return int(code or 0)


def _receive(conn, staging: set[Path]) -> bool:  # noqa: ANN001
    """Handle one message from the worker; False at end of file."""
    global _stage
    try:
        kind, text = conn.recv()
    except (EOFError, OSError):
        return False
    if kind == "stage":
        _stage = text
    elif kind == "staging":
        staging.add(Path(text))
    elif kind in ("stdout", "stderr"):
        stream = getattr(sys, kind)
        with contextlib.suppress(OSError, ValueError):
            stream.write(text)
            if kind == "stderr":
                stream.flush()
    return True


def _signal_sentence(signum: int, memory_mb: int | None) -> str:
    try:
        name = signal.Signals(signum).name
    except ValueError:
        name = str(signum)
    memory_signals = {signal.SIGKILL, signal.SIGSEGV, signal.SIGBUS, signal.SIGABRT}
    if memory_mb and signum in memory_signals:
        return (
            f"romsynth: error: the run ran out of memory in stage: {_stage} (--memory "
            f"{memory_mb} MB; the worker was killed by signal {name})"
        )
    return f"romsynth: error: the worker was killed by signal {name} in stage: {_stage}"


def _kill(child, staging: set[Path]) -> None:  # noqa: ANN001
    if child.pid is None:  # never started
        return
    if child.is_alive():
        child.kill()
    child.join()
    _clean(child.pid, staging)


def _clean(pid: int | None, staging: set[Path]) -> None:
    if pid is None:
        return
    for parent in staging:
        if parent.is_dir():
            for stale in parent.glob(f".staging-*-{pid}"):
                shutil.rmtree(stale, ignore_errors=True)

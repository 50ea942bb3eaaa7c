"""Bounded reading of a problem file.

A problem file may be named by someone else: ``romsynth inspect /dev/zero`` or a FIFO that
nobody writes must not block or fill memory. The path is checked with ``stat`` before it is
opened (a device is never opened), opened with ``O_NONBLOCK`` (a FIFO swapped in meanwhile
does not block the open), checked again with ``fstat`` on the open descriptor (only a
regular file is read), and at most :data:`~romsynth.spec.yamlsafe.MAX_FILE_BYTES` + 1
bytes are read: a larger file is refused without being read whole.
"""

from __future__ import annotations

import os
import stat

from romsynth.core.errors import ProblemError
from romsynth.spec.yamlsafe import MAX_FILE_BYTES

__all__ = ["read_problem_file"]


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "something else"


def read_problem_file(path: str | os.PathLike, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    Raises
    ------
    ProblemError
        (exit code 2, naming the file) when the path cannot be read, is not a regular file
        (a directory, FIFO, device or socket) or holds more than ``limit`` bytes.
    """
    file = str(path)

    def refuse(message: str) -> ProblemError:
        return ProblemError(message, "", file)

    try:
        before = os.stat(path)
    except OSError as exc:
        raise refuse(f"cannot read the file: {exc.strerror or exc}") from None
    except ValueError as exc:  # an embedded NUL in the path
        raise refuse(f"cannot read the file: {exc}") from None
    if not stat.S_ISREG(before.st_mode):
        raise refuse(f"not a regular file but {_kind(before.st_mode)}: nothing is read from it")
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise refuse(f"cannot read the file: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise refuse(f"not a regular file but {_kind(info.st_mode)}: nothing is read from it")
        if info.st_size > limit:
            raise refuse(f"file larger than {limit} bytes ({info.st_size} bytes)")
        chunks: list[bytes] = []
        size = 0
        while size <= limit:
            try:
                chunk = os.read(fd, limit + 1 - size)
            except BlockingIOError:
                raise refuse("the file cannot be read without blocking") from None
            except OSError as exc:
                raise refuse(f"cannot read the file: {exc.strerror or exc}") from None
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise refuse(f"file larger than {limit} bytes")
        return b"".join(chunks)
    finally:
        os.close(fd)

"""The ``romsynth`` command line. Thin: it parses arguments, calls :mod:`romsynth.api` and
prints (progress lines, the certificate summary, errors and exit codes).

Exit codes (:data:`EXIT_CODES`; each command's ``--help`` lists its own): 0 success
(certify: certified; verify: verified), 1 ran to the end with a negative answer, 2 bad
input (a problem or certificate file, an argument, an output folder romsynth may not
write), 3 solver or internal failure, a code mismatch, or a limit (``--timeout``,
``--memory``, disk, a killed worker, an interrupt). A reader that closes the pipe
(``romsynth inspect p.yaml | head -1``) ends the command quietly with exit 0.

With ``--json`` the results are JSON on stdout, and so is an error: one object
``{"error", "exit", "file", "line", "field"}`` (null when unknown) instead of the line
on stderr; the exit codes are the same. Every command runs in a worker under
``--timeout`` and ``--memory`` (:mod:`romsynth.core.limits`), loading included.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from inspect import signature
from pathlib import Path

from romsynth import __version__, api
from romsynth.core.errors import (
    EXIT_BAD_INPUT,
    EXIT_INTERNAL,
    EXIT_NEGATIVE,
    EXIT_OK,
    RomsynthError,
)

__all__ = ["main", "EXIT_CODES"]

#: what each exit code means, per command (printed by ``--help``; the README says the same)
EXIT_CODES = {
    "inspect": ("0  described", "1  the requested interface synthesis does not apply",
                "2  bad input: the problem file (file, line, field and what was expected)"),
    "certify": ("0  certified",
                "1  not certified, refuted by validation, or empirical (no proof)",
                "2  bad input: the problem file, --interface, or an output folder romsynth\n"
                "   may not replace (nothing is written)"),
    "verify": ("0  verified: every claim of a certifying certificate re-established",
               "1  a check fails, or the certificate claims no guarantee (CONFIRMED NOT\n"
               "   CERTIFIED or REJECTED)",
               "2  bad input: a malformed certificate (its JSON path) or problem file"),
    "simulate": ("0  simulated (each run says SAFE or UNSAFE)",
                 "2  bad input: the problem file, --alpha, --start, or the output folder"),
    "emit": ("0  code written and checked",
             "2  bad input: the problem file or an output folder romsynth may not write"),
    "report": ("0  report written",
               "2  bad input: a folder romsynth does not own, or whose certificate or data\n"
               "   cannot be read"),
    "schema": ("0  printed",),
}  # fmt: skip
_FAILURE = {
    "certify": "3  solver or internal failure, code that does not compute what was certified,",
    "emit": "3  internal failure, the emitted code does not compute what the problem defines,",
    "schema": "3  internal failure",
}
_LIMITS = (
    "\n   or a limit: --timeout, --memory, a full disk, a killed worker, an interrupt"
    "\n   (one sentence naming the stage)"
)
_EXAMPLES = {
    "inspect": "romsynth inspect problems/double_integrator.yaml",
    "certify": "romsynth certify problems/double_integrator.yaml --out reports/di",
    "verify": "romsynth verify reports/di/certificate.json problems/double_integrator.yaml",
    "simulate": "romsynth simulate problems/quadrotor.yaml --alpha 2,1,0.5 --horizon 12",
    "emit": "romsynth emit problems/double_integrator.yaml --out reports/di",
    "report": "romsynth report reports/di",
    "schema": "romsynth schema > problem.schema.json",
}

# --json was asked for: errors are one JSON object on stdout (set by main, kept by the worker)
_json_errors = False


def _epilog(command: str) -> str:
    """A command's --help epilog: an example and its exit codes."""
    failure = _FAILURE.get(command, "3  solver or internal failure,")
    codes = (*EXIT_CODES[command], failure + ("" if command == "schema" else _LIMITS))
    lines = "\n".join("  " + c.replace("\n", "\n  ") for c in codes)
    return f"Example:\n  {_EXAMPLES[command]}\n\nExit codes:\n{lines}"


class _Formatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """Help with each option's default (unless the help says it or there is none) and an
    epilog kept as written (the example and the exit codes)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS):
            return text
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """argparse, whose usage errors are JSON on stdout when --json was given (exit 2)."""

    def error(self, message: str):  # noqa: ANN201 - argparse's signature
        if _json_errors:
            _say_error(f"romsynth: error: {self.prog}: {message}", EXIT_BAD_INPUT)
            self.exit(EXIT_BAD_INPUT)
        super().error(message)


def _default(function, name: str):
    """The default of a keyword of an API function (the one place it is written)."""
    return signature(function).parameters[name].default


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)


# --------------------------------------------------------------------------- errors
def _say_error(line: str, code: int, exc: BaseException | None = None) -> None:
    """An error: the line on stderr, or with --json one JSON object on stdout."""
    if not _json_errors:
        print(line, file=sys.stderr)
        return
    from romsynth.core.errors import ProblemError

    located = exc if isinstance(exc, ProblemError) else None
    message = located.message if located is not None else line.removeprefix("romsynth: ")
    record = {
        "error": message.removeprefix("error: "),
        "exit": code,
        "file": None if located is None else located.file,
        "line": None if located is None else located.line,
        "field": (located.path or None) if located is not None else None,
    }
    print(json.dumps(record), flush=True)


def _failed(exc: Exception, args: argparse.Namespace, after: str, nested_input: bool) -> int:
    """Report a failure of the command; its exit code. ``after`` ends an internal failure's
    sentence (what was not written); ``nested_input``: RecursionError is bad input."""
    from romsynth.core.limits import failure_sentence

    if isinstance(exc, RomsynthError):
        located = _located(exc, getattr(args, "problem", None))
        _say_error(f"romsynth: error: {located}", exc.exit_code, located)
        return exc.exit_code
    if nested_input and isinstance(exc, RecursionError):
        _say_error("romsynth: error: input too deeply nested", EXIT_BAD_INPUT)
        return EXIT_BAD_INPUT
    sentence = failure_sentence(exc)  # out of memory, disk full, overflow: no traceback
    if sentence is not None:
        _say_error(f"{sentence}; {after}", EXIT_INTERNAL)
        return EXIT_INTERNAL
    import traceback

    traceback.print_exc()  # an internal failure: exit 3, with the traceback for a bug report
    _say_error(f"romsynth: internal error (exit 3); {after}", EXIT_INTERNAL)
    return EXIT_INTERNAL


def _silence_output() -> None:
    """The reader of our output went away ("| head"): later writes, and the interpreter's
    final flush, go to /dev/null instead of raising BrokenPipeError."""
    import contextlib
    import os

    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError, AttributeError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), stream.fileno())


# --------------------------------------------------------------------------- commands
def _print_json(record: object) -> None:
    print(json.dumps(record, allow_nan=False))


def _cmd_inspect(args: argparse.Namespace) -> int:
    problem = _load_problem(args.problem)
    write = None if args.json else sys.stdout.write
    found = api.inspect_problem(problem, latex=args.latex, write=write)
    if args.json:
        _print_json({"problem": problem.name, "text": found.text, "refusal": found.refusal})
    return EXIT_OK if found.refusal is None else EXIT_NEGATIVE


def _cmd_certify(args: argparse.Namespace) -> int:
    from romsynth.core.limits import report_stage

    if not args.quiet:
        _stderr(f"stage: loading the problem file {args.problem}")
    problem = _load_problem(args.problem)  # bad input: exit 2 before any work or file
    out = Path(args.out) if args.out else api.default_out(problem)
    # the whole command runs in the limited worker (main: _run_bounded), loading included;
    # the output folder is checked (new, empty or owned: exit 2) before any work
    return _certify_body(args, problem, out, report_stage)


def _progress(args: argparse.Namespace):
    """certify's progress lines on stderr (None with --quiet). A condition's line is left
    to the summary on stdout, which lists every condition (each is printed once); with
    --json, which prints no such list, it stays here."""
    if args.quiet:
        return None
    if args.json:
        return _stderr

    def progress(line: str) -> None:
        if not line.startswith(("  [holds] ", "  [FAILS] ")):
            _stderr(line)

    return progress


def _certify_body(args: argparse.Namespace, problem, out, report) -> int:
    """Certify (``api.certify``) and print; ``report`` names the stage to a bounded run."""
    command = "romsynth " + " ".join(sys.argv[1:]) if sys.argv else "romsynth certify"
    options = api.CertifyOptions(
        command=command, validation_starts=args.starts, validation_horizon=args.horizon
    )
    report("certifying (deriving the symbolic model)")
    try:
        black_box = _load_callable(args.interface) if args.interface else None
        result = api.certify(
            problem,
            out,
            validate=not args.no_validate,
            options=options,
            progress=_progress(args),
            black_box=black_box,
            label=_out_label(out, args),
            code_stage=lambda folder, context, cert: _emit_into(folder, context, cert),
        )
    except BrokenPipeError:
        raise  # the reader went away: main ends quietly
    except Exception as exc:
        return _failed(exc, args, "the output folder was not changed", nested_input=False)
    certificate = result.certificate
    if args.json:
        record = json.loads(certificate.summary_line())
        record["certificate"] = str(out / "certificate.json")
        record["report"] = None if result.report is None else str(result.report)
        _print_json(record)
    else:
        _print_certificate(certificate, out, result.report)
    return EXIT_OK if certificate.status == "certified" else EXIT_NEGATIVE


def _emit_into(folder, context, certificate):
    """certify's code stage (``api.default_code_stage`` on the run's products): a module
    attribute, so that a test can stub it and benchmarks/run.py can time it."""
    return api.default_code_stage(folder, context, certificate)


def _out_label(out, args) -> str:
    return f"--out {out}" if getattr(args, "out", None) else f"the output folder {out}"


def _load_problem(path):
    """Load and validate a problem file (the spec package refuses bad input, exit 2)."""
    return api.load_problem(path)


def _located(exc: RomsynthError, problem_path) -> RomsynthError:
    """A ProblemError raised after loading (no file yet) names the problem file."""
    from romsynth.core.errors import ProblemError

    if isinstance(exc, ProblemError) and exc.file is None and problem_path:
        return exc.located(str(problem_path))
    return exc


def _cmd_emit(args: argparse.Namespace) -> int:
    problem = _load_problem(args.problem)
    out = Path(args.out) if args.out else api.default_out(problem)
    result = api.emit(problem, out, label=_out_label(out, args))
    check, digest, match = result.check, result.certificate_digest, result.match
    worst = max(check.worst_error.values()) if check.worst_error else 0.0
    if args.json:
        _print_json({
            "status": check.status, "worst_error": worst, "tolerance": check.tolerance,
            "points": check.points, "folder": str(result.folder), "certificate_digest": digest,
            "matches_certificate": None if match is None else match.ok,
        })  # fmt: skip
        return EXIT_OK
    print(
        f"code: {check.status}; worst scaled error {worst:.3g} (tolerance {check.tolerance:.0e})"
        f" on {check.points} points; written to {result.folder}"
    )
    if match is not None:  # certificate.json is never changed by emit
        if match.ok:
            print(f"certificate digest {digest}: code/ matches the certificate's code record")
        else:
            print(
                f"note: the code carries certificate digest {digest}, but code/ no longer "
                f"matches the certificate's code record ({match.detail}); "
                "certificate.json was not changed, so `romsynth verify` reports DIFFERS "
                "until `romsynth certify` is run again"
            )
    return EXIT_OK


def _load_callable(spec: str):
    """A user's trusted black-box interface ``module:function`` (never from the problem file)."""
    import importlib

    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise SystemExit("romsynth: error: --interface expects module:function")
    sys.path.insert(0, ".")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise SystemExit(f"romsynth: error: --interface {spec}: {exc}") from None


def _print_certificate(certificate, out, report: Path | None = None) -> None:
    """The human summary: verdict, sentences, validation, every condition once, the files
    written (report.html last, when written)."""
    level = "" if certificate.strength is None else f" ({certificate.strength.level})"
    print(f"{certificate.problem}: {certificate.status.upper()}{level}")
    print(certificate.summary)
    print(f"guarantee: {certificate.guarantee}")
    if certificate.status in ("certified", "empirical"):
        print(f"scope: {certificate.scope}")
    for note in certificate.notes:
        print(f"note: {note}")
    for line in api.validation_lines(certificate):
        print(line)
    for c in certificate.conditions:
        mark = "holds" if c.holds else "FAILS"
        print(f"  [{mark:5}] {c.key:22} {c.label:9} {c.detail}")
    print(f"written: {out / 'certificate.json'}")
    if report is not None:
        print(f"report: {report}")


def _verdict(report) -> str:
    """verify's last line: VERIFIED, REJECTED or CONFIRMED NOT CERTIFIED."""
    failing = ", ".join(c.key for c in report.checks if not c.holds)
    if report.negative:  # never exit 0 for a certificate that claims no guarantee
        if report.ok:
            return "CONFIRMED NOT CERTIFIED: the certificate's negative verdict was re-checked"
        return f"REJECTED: the negative verdict does not hold up: {failing}"
    if report.ok:
        return "VERIFIED: every condition of the certificate was re-established independently"
    return f"REJECTED: {failing}"


def _cmd_verify(args: argparse.Namespace) -> int:
    from romsynth.core.limits import report_stage

    def progress(line: str) -> None:
        if not args.json:
            print(line)
        key = line.split("]", 1)[-1].split()  # "  [holds] key detail": the last check
        report_stage(f"verifying (after the check {key[0]})" if key else "verifying")

    if not args.json:
        print(f"verifying {args.certificate} against {args.problem}")
    report = api.verify(args.certificate, args.problem, progress=progress)
    code = EXIT_OK if report.ok and not report.negative else EXIT_NEGATIVE
    if args.json:
        checks = [
            {"key": c.key, "holds": c.holds, "detail": c.detail, "field": c.field or None}
            for c in report.checks
        ]
        _print_json({
            "certificate": args.certificate, "problem": args.problem,
            "verdict": _verdict(report).split(":", 1)[0], "ok": report.ok,
            "negative": report.negative, "exit": code, "checks": checks,
        })  # fmt: skip
    else:
        print(_verdict(report))
    return code


def _cmd_simulate(args: argparse.Namespace) -> int:
    problem = _load_problem(args.problem)
    alphas = _floats(args.alpha, "--alpha") if args.alpha else None
    start = _floats(args.start, "--start") if args.start else None
    out = Path(args.out) if args.out else api.default_out(problem)
    result = api.simulate(
        problem,
        alphas,
        mu=args.mu,
        epsilon=args.epsilon,
        start=start,
        horizon=args.horizon,
        out=out,
        progress=None if args.quiet else _stderr,
        label=_out_label(out, args),
    )
    for run in result.runs:
        line = run.summary()
        if args.json:
            print(json.dumps(line))
        else:
            guarantee = "not certified" if line["c"] is None else f"certified, c = {line['c']:.4g}"
            print(
                f"alpha = {line['alpha']:<6g} min h = {line['min_h']:+.4g} at "
                f"t = {line['min_h_time']:.3g} s, max tracking error = "
                f"{line['max_tracking_error']:.4g}, {'SAFE' if line['safe'] else 'UNSAFE'}; "
                f"{guarantee}"
            )
    return EXIT_OK


def _cmd_report(args: argparse.Namespace) -> int:
    files = api.write_report(args.folder, args.problem)
    if args.json:
        _print_json({
            "html": str(files.html), "markdown": str(files.markdown),
            "figures": [str(f) for f in files.figures],
            "missing": [{"figure": n, "reason": r} for n, r in files.missing],
            "warnings": list(files.warnings),
        })  # fmt: skip
        return EXIT_OK
    for name, reason in files.missing:
        print(f"figure {name} not drawn: {reason}")
    for warning in files.warnings:
        print(f"warning: {warning}")
    print(f"written: {files.html} and {files.markdown} ({len(files.figures)} figures)")
    return EXIT_OK


def _floats(text: str, flag: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"romsynth: error: {flag} expects comma-separated numbers") from None


def _cmd_schema(args: argparse.Namespace) -> int:
    sys.stdout.write(json.dumps(api.schema(certificate=args.certificate), indent=2) + "\n")
    return EXIT_OK


# --------------------------------------------------------------------------- the parser
def _command(sub, name: str, help: str) -> argparse.ArgumentParser:  # noqa: A002
    """A sub-command whose --help shows the defaults, an example and the exit codes."""
    return sub.add_parser(
        name, help=help, description=help[0].upper() + help[1:] + ".",
        epilog=_epilog(name), formatter_class=_Formatter,
    )  # fmt: skip


def _add_json(command: argparse.ArgumentParser, what: str) -> None:
    command.add_argument(
        "--json",
        action="store_true",
        help=f"{what}; an error is one JSON object {{error, exit, file, line, field}} on stdout",
    )


def _parser() -> argparse.ArgumentParser:
    codes = "\n".join(f"  {c}" for c in ("0  success", "1  ran to the end, negative answer",
                      "2  bad input", "3  solver or internal failure, or a limit"))  # fmt: skip
    parser = _Parser(
        prog="romsynth",
        description="Safety-critical controller synthesis with reduced-order models.",
        epilog=f"Example:\n  {_EXAMPLES['certify']}\n\nExit codes (per command: romsynth "
        f"COMMAND --help):\n{codes}",
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"romsynth {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    inspect = _command(sub, "inspect", "print what romsynth derives from a problem file")
    inspect.add_argument("problem", help="the problem file (YAML)")
    inspect.add_argument("--latex", action="store_true", help="print LaTeX instead of text")
    _add_json(inspect, "print one JSON object {problem, text, refusal}")
    _add_limits(inspect)
    inspect.set_defaults(run=_cmd_inspect)

    _add_certify(sub)
    _add_simulate(sub)

    emi = _command(sub, "emit", "emit and check C99 / Python code for the filter")
    emi.add_argument("problem", help="the problem file (YAML)")
    emi.add_argument("--out", help="folder (default reports/<name>/); writes code/")
    _add_json(emi, "print the code check as one JSON object")
    _add_limits(emi)
    emi.set_defaults(run=_cmd_emit)

    rep = _command(sub, "report", "(re)write DIR/report.html and report.md from DIR")
    rep.add_argument("folder", help="the certificate folder (DIR/certificate.json)")
    rep.add_argument("--problem", help="the problem file (default: the certificate's)")
    _add_json(rep, "print the files written as one JSON object")
    _add_limits(rep)
    rep.set_defaults(run=_cmd_report)

    _add_verify(sub)
    schema = _command(sub, "schema", "print the problem file's JSON Schema")
    schema.add_argument(
        "--certificate",
        action="store_true",
        help="print certificate.json's JSON Schema instead (advisory fields are marked)",
    )
    _add_json(schema, "the schema is JSON in any case")
    schema.set_defaults(run=_cmd_schema)
    return parser


def _add_verify(sub) -> None:
    ver = _command(sub, "verify", "re-check a certificate independently (no solver)")
    ver.add_argument("certificate", help="DIR/certificate.json")
    ver.add_argument("problem", help="the problem file it claims to certify")
    _add_json(ver, "print the verdict and every check as one JSON object")
    _add_limits(ver)
    ver.set_defaults(run=_cmd_verify)


def _add_certify(sub) -> None:
    """``romsynth certify``: its defaults are api.certify's and CertifyOptions'."""
    cert = _command(sub, "certify", "certify a problem: simulation function and Theorem 2")
    cert.add_argument("problem", help="the problem file (YAML)")
    cert.add_argument("--out", help="output folder (default reports/<name>/)")
    _add_json(cert, "print the summary as one JSON line (with the report.html path)")
    cert.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    cert.add_argument(
        "--interface",
        help="module:function, a trusted Python callable k(x, r, r_ff) -> u for a "
        "black-box interface (empirical route)",
    )
    _add_limits(cert)
    defaults = api.CertifyOptions()
    cert.add_argument(
        "--no-validate",
        action="store_true",
        default=not _default(api.certify, "validate"),
        help="skip validation by simulation",
    )
    cert.add_argument(
        "--starts",
        type=int,
        default=defaults.validation_starts,
        help="validation starts sampled in W",
    )
    cert.add_argument(
        "--horizon",
        type=float,
        default=defaults.validation_horizon,
        help="validation horizon (s)",
    )
    cert.set_defaults(run=_cmd_certify)


def _add_simulate(sub) -> None:
    """``romsynth simulate``: its defaults are api.simulate's."""
    sim = _command(sub, "simulate", "simulate the closed loop for one or more alphas")
    sim.add_argument("problem", help="the problem file (YAML)")
    sim.add_argument("--alpha", help="comma-separated alphas, e.g. 2,1,0.5 (default: the "
                     "problem's safety.alpha)")  # fmt: skip
    sim.add_argument("--mu", type=float, help="override mu")
    sim.add_argument("--epsilon", type=float, help="override epsilon")
    sim.add_argument("--start", help="comma-separated FOM start state")
    horizon = _default(api.simulate, "horizon")
    sim.add_argument("--horizon", type=float, default=horizon, help="seconds")
    sim.add_argument("--out", help="output folder (default reports/<name>/); writes data/")
    _add_json(sim, "one JSON line per run")
    sim.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    _add_limits(sim)
    sim.set_defaults(run=_cmd_simulate)


_MAX_MEMORY_MB = 1 << 40  # RLIMIT_AS in bytes must fit in 64 bits


def _timeout_seconds(text: str) -> float:
    """--timeout: a finite number of seconds >= 0; 0 means no time limit."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if value != value or value in (float("inf"), float("-inf")) or value < 0:
        raise argparse.ArgumentTypeError(
            f"expected a finite number of seconds >= 0 (0: no time limit), got {text!r}"
        )
    return value


def _memory_mb(text: str) -> int:
    """--memory: a whole number of MB >= 1; 0 means no memory limit."""
    try:
        value = int(text.strip())
    except ValueError:
        value = -1
    if not 0 <= value <= _MAX_MEMORY_MB:
        raise argparse.ArgumentTypeError(
            f"expected a whole number of MB between 1 and {_MAX_MEMORY_MB} (0: no memory "
            f"limit), got {text!r}"
        )
    return value


def _add_limits(command: argparse.ArgumentParser) -> None:
    """--timeout and --memory: the whole command, loading included, runs under them."""
    command.add_argument(
        "--timeout",
        type=_timeout_seconds,
        default=3600.0,
        help="time limit in seconds for the whole command, loading included (0: none)",
    )
    command.add_argument(
        "--memory",
        type=_memory_mb,
        default=8192,
        help="memory limit in MB for the whole command (0: none)",
    )


def _run_bounded(args: argparse.Namespace) -> int:
    """Run the command in a worker under --timeout and --memory (romsynth.core.limits), or in this
    process when the command has no limits (schema) or both are 0."""
    timeout, memory = getattr(args, "timeout", 0), getattr(args, "memory", 0)
    if not timeout and not memory:
        return _guarded(args)
    from romsynth.core.limits import run_limited

    return run_limited(
        lambda _report: _guarded(args), timeout=timeout, memory_mb=memory, say=_say_error
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    A reader that closed our output ("| head -1") ends the command quietly with exit 0:
    BrokenPipeError is caught here (and in the worker), and stdout is pointed at /dev/null
    so that the interpreter's final flush does not raise again."""
    global _json_errors
    argv = sys.argv[1:] if argv is None else list(argv)
    _json_errors = "--json" in argv  # for argparse's own errors; the parsed flag below
    try:
        try:
            args = _parser().parse_args(argv)
        except SystemExit as exc:  # argparse: 2 for usage errors, 0 for --help
            return int(exc.code or 0)
        _json_errors = bool(getattr(args, "json", False))
        code = _run_bounded(args)
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        _silence_output()
        return EXIT_OK


def _guarded(args: argparse.Namespace) -> int:
    """Run the command; every failure becomes its exit code and a message (in the worker)."""
    from romsynth.core.limits import report_stage

    report_stage(f"starting {args.command} (importing the libraries)")
    try:
        code = args.run(args)
        sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
        return code
    except BrokenPipeError:  # the reader of our output went away ("| head"): stop quietly
        _silence_output()
        return EXIT_OK
    except SystemExit as exc:  # a usage error found while running (--interface, --alpha)
        if isinstance(exc.code, str):
            _say_error(exc.code, EXIT_BAD_INPUT)
            return EXIT_BAD_INPUT
        return int(exc.code or 0)
    except KeyboardInterrupt:
        _say_error("romsynth: interrupted", EXIT_INTERNAL)
        return EXIT_INTERNAL
    except Exception as exc:
        return _failed(exc, args, "nothing was written", nested_input=True)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

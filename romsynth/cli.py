"""The ``romsynth`` command line. Thin: it parses arguments, calls :mod:`romsynth.api` and
prints (progress lines, the certificate summary, errors and exit codes).

Exit codes: 0 success, 1 ran but negative, 2 bad input, 3 solver or internal failure.
Every command runs in a worker under ``--timeout`` and ``--memory``
(:mod:`romsynth.core.limits`), loading included.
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

__all__ = ["main"]


def _default(function, name: str):
    """The default of a keyword of an API function (the one place it is written)."""
    return signature(function).parameters[name].default


def _stderr(line: str) -> None:
    print(line, file=sys.stderr)


def _cmd_inspect(args: argparse.Namespace) -> int:
    problem = _load_problem(args.problem)
    found = api.inspect_problem(problem, latex=args.latex, write=sys.stdout.write)
    return EXIT_OK if found.refusal is None else EXIT_NEGATIVE


def _cmd_certify(args: argparse.Namespace) -> int:
    from romsynth.core.limits import report_stage

    problem = _load_problem(args.problem)  # bad input: exit 2 before any work or file
    out = Path(args.out) if args.out else api.default_out(problem)
    # the whole command runs in the limited worker (main: _run_bounded), loading included;
    # the output folder is checked (new, empty or owned: exit 2) before any work
    return _certify_body(args, problem, out, report_stage)


def _certify_body(args: argparse.Namespace, problem, out, report) -> int:
    """Certify (``api.certify``) and print; ``report`` names the stage to a bounded run."""
    from romsynth.core.limits import failure_sentence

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
            progress=None if args.quiet else _stderr,
            black_box=black_box,
            label=_out_label(out, args),
            code_stage=lambda folder, context, cert: _emit_into(folder, context, cert),
        )
    except RomsynthError as exc:
        print(f"romsynth: error: {_located(exc, args.problem)}", file=sys.stderr)
        return exc.exit_code
    except Exception as exc:  # an internal failure: exit 3, with the traceback for a bug report
        sentence = failure_sentence(exc)  # out of memory, disk full, overflow: no traceback
        if sentence is not None:
            print(f"{sentence}; the output folder was not changed", file=sys.stderr)
            return EXIT_INTERNAL
        import traceback

        traceback.print_exc()
        print(
            "romsynth: internal error (exit 3); the output folder was not changed", file=sys.stderr
        )
        return EXIT_INTERNAL
    certificate = result.certificate
    if args.json:
        print(certificate.summary_line())
    else:
        _print_certificate(certificate, out)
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
    check, digest = result.check, result.certificate_digest
    worst = max(check.worst_error.values()) if check.worst_error else 0.0
    print(
        f"code: {check.status}; worst scaled error {worst:.3g} (tolerance {check.tolerance:.0e})"
        f" on {check.points} points; written to {result.folder}"
    )
    if result.match is not None:  # certificate.json is never changed by emit
        if result.match.ok:
            print(f"certificate digest {digest}: code/ matches the certificate's code record")
        else:
            print(
                f"note: the code carries certificate digest {digest}, but code/ no longer "
                f"matches the certificate's code record ({result.match.detail}); "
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


def _print_certificate(certificate, out) -> None:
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


def _cmd_verify(args: argparse.Namespace) -> int:
    from romsynth.core.limits import report_stage

    def progress(line: str) -> None:
        print(line)
        key = line.split("]", 1)[-1].split()  # "  [holds] key detail": the last check
        report_stage(f"verifying (after the check {key[0]})" if key else "verifying")

    print(f"verifying {args.certificate} against {args.problem}")
    report = api.verify(args.certificate, args.problem, progress=progress)
    if report.negative:
        # never exit 0 for a certificate that claims no guarantee
        if report.ok:
            print("CONFIRMED NOT CERTIFIED: the certificate's negative verdict was re-checked")
        else:
            failing = [c.key for c in report.checks if not c.holds]
            print(f"REJECTED: the negative verdict does not hold up: {', '.join(failing)}")
        return EXIT_NEGATIVE
    if report.ok:
        print("VERIFIED: every condition of the certificate was re-established independently")
        return EXIT_OK
    failing = [c.key for c in report.checks if not c.holds]
    print(f"REJECTED: {', '.join(failing)}")
    return EXIT_NEGATIVE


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


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="romsynth",
        description="Safety-critical controller synthesis with reduced-order models.",
    )
    parser.add_argument("--version", action="version", version=f"romsynth {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    inspect = sub.add_parser("inspect", help="print what romsynth derives from a problem file")
    inspect.add_argument("problem", help="the problem file (YAML)")
    inspect.add_argument("--latex", action="store_true", help="print LaTeX instead of text")
    _add_limits(inspect)
    inspect.set_defaults(run=_cmd_inspect)

    _add_certify(sub)
    _add_simulate(sub)

    emi = sub.add_parser("emit", help="emit and check C99 / Python code for the filter")
    emi.add_argument("problem", help="the problem file (YAML)")
    emi.add_argument("--out", help="folder (default reports/<name>/); writes code/")
    _add_limits(emi)
    emi.set_defaults(run=_cmd_emit)

    rep = sub.add_parser("report", help="(re)write DIR/report.html and report.md from DIR")
    rep.add_argument("folder", help="the certificate folder (DIR/certificate.json)")
    rep.add_argument("--problem", help="the problem file (default: the certificate's)")
    _add_limits(rep)
    rep.set_defaults(run=_cmd_report)

    ver = sub.add_parser("verify", help="re-check a certificate independently (no solver)")
    ver.add_argument("certificate", help="DIR/certificate.json")
    ver.add_argument("problem", help="the problem file it claims to certify")
    _add_limits(ver)
    ver.set_defaults(run=_cmd_verify)

    schema = sub.add_parser("schema", help="print the problem file's JSON Schema")
    schema.add_argument(
        "--certificate",
        action="store_true",
        help="print certificate.json's JSON Schema instead (advisory fields are marked)",
    )
    schema.set_defaults(run=_cmd_schema)
    return parser


def _add_certify(sub) -> None:
    """``romsynth certify``: its defaults are api.certify's and CertifyOptions'."""
    cert = sub.add_parser("certify", help="certify a problem: simulation function and Theorem 2")
    cert.add_argument("problem", help="the problem file (YAML)")
    cert.add_argument("--out", help="output folder (default reports/<name>/)")
    cert.add_argument("--json", action="store_true", help="print the summary as one JSON line")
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
        help=f"validation starts sampled in W (default {defaults.validation_starts})",
    )
    cert.add_argument(
        "--horizon",
        type=float,
        default=defaults.validation_horizon,
        help=f"validation horizon (s, default {defaults.validation_horizon:g})",
    )
    cert.set_defaults(run=_cmd_certify)


def _add_simulate(sub) -> None:
    """``romsynth simulate``: its defaults are api.simulate's."""
    sim = sub.add_parser("simulate", help="simulate the closed loop for one or more alphas")
    sim.add_argument("problem", help="the problem file (YAML)")
    sim.add_argument("--alpha", help="comma-separated alphas, e.g. 2,1,0.5")
    sim.add_argument("--mu", type=float, help="override mu")
    sim.add_argument("--epsilon", type=float, help="override epsilon")
    sim.add_argument("--start", help="comma-separated FOM start state")
    horizon = _default(api.simulate, "horizon")
    sim.add_argument(
        "--horizon", type=float, default=horizon, help=f"seconds (default {horizon:g})"
    )
    sim.add_argument("--out", help="output folder (default reports/<name>/); writes data/")
    sim.add_argument("--json", action="store_true", help="one JSON line per run")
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
        help="time limit in seconds for the whole command, loading included (0: none; "
        "default 3600)",
    )
    command.add_argument(
        "--memory",
        type=_memory_mb,
        default=8192,
        help="memory limit in MB for the whole command (0: none; default 8192)",
    )


def _run_bounded(args: argparse.Namespace) -> int:
    """Run the command in a worker under --timeout and --memory (romsynth.core.limits), or in this
    process when the command has no limits (schema) or both are 0."""
    timeout, memory = getattr(args, "timeout", 0), getattr(args, "memory", 0)
    if not timeout and not memory:
        return _guarded(args)
    from romsynth.core.limits import run_limited

    return run_limited(lambda _report: _guarded(args), timeout=timeout, memory_mb=memory)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: 2 for usage errors, 0 for --help
        return int(exc.code or 0)
    return _run_bounded(args)


def _guarded(args: argparse.Namespace) -> int:
    """Run the command; every failure becomes its exit code and a message (in the worker)."""
    from romsynth.core.limits import failure_sentence, report_stage

    report_stage(f"starting {args.command} (importing the libraries)")
    try:
        return args.run(args)
    except BrokenPipeError:  # the reader of our output went away ("| head"): stop quietly
        import contextlib
        import os

        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except SystemExit as exc:  # a usage error found while running (--interface, --alpha)
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
            return EXIT_BAD_INPUT
        return int(exc.code or 0)
    except RomsynthError as exc:
        print(f"romsynth: error: {_located(exc, getattr(args, 'problem', None))}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("romsynth: interrupted", file=sys.stderr)
        return EXIT_INTERNAL
    except RecursionError:
        print("romsynth: error: input too deeply nested", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # an internal failure: exit 3, with the traceback for a bug report
        sentence = failure_sentence(exc)  # out of memory, disk full, overflow: no traceback
        if sentence is not None:
            print(f"{sentence}; nothing was written", file=sys.stderr)
            return EXIT_INTERNAL
        import traceback

        traceback.print_exc()
        print("romsynth: internal error (exit 3); nothing was written", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

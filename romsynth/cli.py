"""The ``romsynth`` command line. Thin: it parses arguments and wires the stages.

Exit codes: 0 success, 1 ran but negative, 2 bad input, 3 solver or internal failure.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from romsynth import __version__
from romsynth.core.errors import (
    EXIT_BAD_INPUT,
    EXIT_INTERNAL,
    EXIT_NEGATIVE,
    EXIT_OK,
    RomsynthError,
)

__all__ = ["main"]


def _cmd_inspect(args: argparse.Namespace) -> int:
    from romsynth.core.limits import report_stage
    from romsynth.filters.problem import filter_diagnostics, problem_filter
    from romsynth.model.symbolic import derive_model
    from romsynth.report.describe import describe_filter, describe_model, describe_synthesis

    problem = _load_problem(args.problem)
    synthesized, refusal = None, None
    if problem.interface.synthesis is not None:
        from romsynth.interface.synthesis import SynthesisRefusal, synthesize_interface

        report_stage("synthesizing the interface")
        try:
            synthesized = synthesize_interface(problem)
            problem = synthesized.problem
        except SynthesisRefusal as exc:
            refusal = str(exc)
    report_stage("deriving the model")
    model = derive_model(problem)
    sys.stdout.write(describe_model(model, latex=args.latex))
    if problem.interface.synthesis is not None:
        sys.stdout.write("\n" + describe_synthesis(synthesized, refusal, args.latex))
    report_stage("deriving the filter")
    rom_filter = problem_filter(problem)
    diagnostics = filter_diagnostics(problem, rom_filter)
    sys.stdout.write("\n" + describe_filter(rom_filter, diagnostics, args.latex))
    return EXIT_OK if refusal is None else EXIT_NEGATIVE


def _cmd_certify(args: argparse.Namespace) -> int:
    from pathlib import Path

    from romsynth.core.limits import note_output_parent, report_stage

    problem = _load_problem(args.problem)  # bad input: exit 2 before any work or file
    out = Path(args.out) if args.out else Path("reports") / problem.name
    # the output folder is replaced whole: only a new, empty or owned one (exit 2, no work)
    _check_out(out, out, args)
    # the whole command runs in the limited worker (main: _run_bounded), loading included
    note_output_parent(out.resolve().parent)
    return _certify_body(args, problem, out, report_stage)


def _certify_body(args: argparse.Namespace, problem, out, report) -> int:
    from romsynth.core.errors import RomsynthError
    from romsynth.core.limits import exit_if_orphaned, failure_sentence
    from romsynth.core.output import OutputFolder
    from romsynth.pipeline.certify import CertifyOptions, certify_run, validate_run

    def progress(line: str) -> None:
        if line.startswith("["):
            report(line.split("] ", 1)[-1])
        if not args.quiet:
            print(line, file=sys.stderr)

    command = "romsynth " + " ".join(sys.argv[1:]) if sys.argv else "romsynth certify"
    options = CertifyOptions(
        command=command,
        validation_starts=args.starts,
        validation_horizon=args.horizon,
    )
    try:
        black_box = _load_callable(args.interface) if args.interface else None
        run = certify_run(problem, options, progress, black_box=black_box)
        if not args.no_validate:
            run = validate_run(run)
        certificate = run.certificate
        report("writing the output folder")
        with OutputFolder(out, label=_out_label(out, args)) as folder:
            (folder.path / "certificate.json").write_text(certificate.to_json())
            if certificate.status in ("certified", "empirical"):
                from romsynth.validation.nominal import write_nominal

                report("simulating the nominal run for the report")
                write_nominal(folder.path, problem, certificate)
            report("emitting and checking the controller code")
            certificate, code_ok = _emit_into(folder.path, problem, certificate)
            (folder.path / "certificate.json").write_text(certificate.to_json())
            if not code_ok:
                print(
                    "romsynth: error: the emitted code does not compute what was certified "
                    f"({certificate.code.get('reason', '')}); nothing was written",
                    file=sys.stderr,
                )
                return EXIT_INTERNAL
            report("writing the report")
            from romsynth.report import write_report

            write_report(folder.path, args.problem)
            exit_if_orphaned()  # the parent died (kill -9): never swap in the folder
            folder.commit()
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
    if args.json:
        print(certificate.summary_line())
    else:
        _print_certificate(certificate, out)
    return EXIT_OK if certificate.status == "certified" else EXIT_NEGATIVE


def _out_label(out, args) -> str:
    return f"--out {out}" if getattr(args, "out", None) else f"the output folder {out}"


def _check_out(out, target, args) -> None:
    """Before any work: refuse (exit 2) an output folder ``out`` that holds the problem
    file, that romsynth does not own (romsynth.core.output: new, empty, or exactly its
    manifest), or where ``target`` (``out`` or the sub-folder written) cannot be written."""
    from romsynth.core.output import check_owned, check_writable, refuse_holding

    label = _out_label(out, args)
    refuse_holding(out, args.problem, label)
    check_owned(out, label, "replace" if target == out else "write into")
    check_writable(target, label)


def _load_problem(path):
    """Load and validate a problem file (the spec package refuses bad input, exit 2)."""
    from romsynth.core.limits import report_stage

    report_stage("loading the problem")
    from romsynth.spec import load_problem

    return load_problem(path)


def _located(exc: RomsynthError, problem_path) -> RomsynthError:
    """A ProblemError raised after loading (no file yet) names the problem file."""
    from romsynth.core.errors import ProblemError

    if isinstance(exc, ProblemError) and exc.file is None and problem_path:
        return exc.located(str(problem_path))
    return exc


def _emit_into(folder, problem, certificate):
    """Write DIR/code/ and record its check in the certificate; (certificate, ok).

    The code carries the certificate's digest (everything but ``code``, so the code record
    added here leaves it unchanged); the record holds that digest and every code file's
    SHA-256 (``certificate_digest``, ``files``: see romsynth.certificate.digest)."""
    import dataclasses

    from romsynth.certificate.digest import certificate_digest, code_files
    from romsynth.emit import emit, verify_emitted
    from romsynth.filters.problem import problem_filter
    from romsynth.pipeline.sweep import cert_problem

    digest = certificate_digest(json.loads(certificate.to_json()))
    concrete = cert_problem(problem)
    rom_filter = problem_filter(concrete)
    emitted = emit(
        concrete, rom_filter, folder / "code", certificate=certificate, certificate_digest=digest
    )
    check = verify_emitted(emitted, concrete, rom_filter)
    record = check.record()
    record["issf_margin_vs_rounding"] = _margin_vs_rounding(
        concrete, rom_filter, certificate, record
    )
    record["certificate_digest"] = digest
    record["files"] = code_files(folder / "code")
    certificate = dataclasses.replace(certificate, code=record)
    if certificate_digest(json.loads(certificate.to_json())) != digest:  # the code is outside
        raise RuntimeError("the certificate digest changed when the code record was added")
    return certificate, check.status != "mismatch"


def _margin_vs_rounding(problem, rom_filter, certificate, record) -> dict[str, object]:
    """Does the sound lower bound of the ISSf margin a.kappa - b over Y_cbar exceed what the
    emitted code's rounding can change? The code's kappa differs from the exact one by at
    most err = worst scaled error x scale (per component, measured), so a.kappa moves by at
    most sup ||a|| ||err||; the condition a.kappa > b survives rounding when
    inf margin > that (certification doc, section 2; interval bounds)."""
    import math

    import sympy as sp

    from romsynth.bounds import Box, inf, sup_norm

    cbar_q = certificate.constant("cbar")
    if cbar_q is None or not record.get("worst_error"):
        return {"checked": False, "reason": "no relevant region in the certificate"}
    ws = problem.certificate.workspace
    box = Box(
        tuple(ws.symbols), tuple(float(v) for v in ws.lower), tuple(float(v) for v in ws.upper)
    )
    region = (rom_filter.h, sp.Float(cbar_q.value))
    forms = list(rom_filter.margin_excess_forms) or [rom_filter.margin_excess_expr]
    margin = inf(
        forms[0],
        box,
        region=region,
        alternatives=forms[1:],
        rel_tol=0.5,
        max_boxes=3000,
        time_limit=60,
    )
    norm_a = sup_norm(rom_filter.a, box, region=region, rel_tol=0.1, max_boxes=2000, time_limit=60)
    err = record["worst_error"].get("kappa", 0.0) * math.hypot(*record["scale"]["kappa"])
    effect = None if norm_a.upper is None else norm_a.upper * err
    proved = margin.rigorous is not None and effect is not None and margin.rigorous > effect
    return {
        "checked": True,
        "holds": bool(proved),
        "margin_lower_bound": margin.rigorous,
        "margin_sampled": margin.sampled,
        "rounding_effect_bound": effect,
        "label": "interval" if proved else "sampled",
        "detail": (
            f"inf over Y_cbar of a.kappa - b >= {margin.rigorous} > sup||a|| x kappa error = "
            f"{effect:.3g}"
            if proved
            else f"not shown: the sound lower bound of the margin is {margin.rigorous} (sampled "
            f"{margin.sampled}), the rounding effect bound {effect}; the margin is too thin "
            "for the interval bound at this budget (smooth filters with sharp smoothing, "
            "e.g. softplus, have exponentially small margins where the filter is active)"
        ),
    }


def _cmd_emit(args: argparse.Namespace) -> int:
    from pathlib import Path

    from romsynth.certificate.digest import certificate_digest, check_code_folder
    from romsynth.certificate.records import Certificate
    from romsynth.core.limits import exit_if_orphaned, note_output_parent, report_stage
    from romsynth.core.output import OutputFolder
    from romsynth.emit import emit, verify_emitted
    from romsynth.filters.problem import problem_filter
    from romsynth.pipeline.sweep import cert_problem

    problem = _load_problem(args.problem)
    out = Path(args.out) if args.out else Path("reports") / problem.name
    note_output_parent(out.resolve())
    _check_out(out, out / "code", args)  # writes code/ into an owned folder only
    certificate, digest = None, None
    if (out / "certificate.json").exists():
        report_stage("reading the certificate")
        text = (out / "certificate.json").read_text()
        certificate = Certificate.from_json(text, str(out / "certificate.json"))
        digest = certificate_digest(json.loads(text))  # of the file as it is
        if certificate.problem_sha256 != problem.source.sha256:
            certificate, digest = None, None  # another problem's: emit without V and B
    report_stage("emitting and checking the controller code")
    concrete = cert_problem(problem)
    rom_filter = problem_filter(concrete)
    with OutputFolder(out / "code", root=out, label=_out_label(out, args)) as folder:
        emitted = emit(
            concrete, rom_filter, folder.path, certificate=certificate, certificate_digest=digest
        )
        check = verify_emitted(emitted, concrete, rom_filter)
        if check.status == "mismatch":
            print(f"romsynth: error: emitted code mismatch: {check.reason}", file=sys.stderr)
            return EXIT_INTERNAL
        exit_if_orphaned()
        folder.commit()
    worst = max(check.worst_error.values()) if check.worst_error else 0.0
    print(
        f"code: {check.status}; worst scaled error {worst:.3g} (tolerance {check.tolerance:.0e})"
        f" on {check.points} points; written to {out / 'code'}"
    )
    if certificate is not None:  # certificate.json is never changed by emit
        match = check_code_folder(out / "certificate.json")
        if match.ok:
            print(f"certificate digest {digest}: code/ matches the certificate's code record")
        else:
            print(
                f"note: the code carries certificate digest {digest}, but code/ no longer "
                f"matches the certificate's code record ({match.detail}); certificate.json "
                "was not changed, so `romsynth verify` reports DIFFERS until `romsynth "
                "certify` is run again"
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
    print(f"{certificate.problem}: {certificate.status.upper()}")
    print(certificate.summary)
    print(f"guarantee: {certificate.guarantee}")
    if certificate.status in ("certified", "empirical"):
        print(f"scope: {certificate.scope}")
    for note in certificate.notes:
        print(f"note: {note}")
    for c in certificate.conditions:
        mark = "holds" if c.holds else "FAILS"
        print(f"  [{mark:5}] {c.key:22} {c.label:9} {c.detail}")
    print(f"written: {out / 'certificate.json'}")


def _cmd_verify(args: argparse.Namespace) -> int:
    from romsynth.core.limits import report_stage
    from romsynth.verify import verify

    def progress(line: str) -> None:
        print(line)
        key = line.split("]", 1)[-1].split()  # "  [holds] key detail": the last check
        report_stage(f"verifying (after the check {key[0]})" if key else "verifying")

    print(f"verifying {args.certificate} against {args.problem}")
    report_stage("reading the certificate and the problem")
    report = verify(args.certificate, args.problem, progress=progress)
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
    from pathlib import Path

    import numpy as np

    from romsynth.core.limits import exit_if_orphaned, note_output_parent, report_stage
    from romsynth.core.output import OutputFolder
    from romsynth.pipeline.sweep import Overrides, run_sweep

    problem = _load_problem(args.problem)
    alphas = _floats(args.alpha, "--alpha") if args.alpha else [float(problem.safety.alpha)]
    start = tuple(_floats(args.start, "--start")) if args.start else None
    overrides = Overrides(None, args.mu, args.epsilon, start, args.horizon)
    progress = (lambda line: None) if args.quiet else (lambda line: print(line, file=sys.stderr))
    out = Path(args.out) if args.out else Path("reports") / problem.name
    _check_out(out, out / "data", args)  # writes data/ into an owned folder only
    note_output_parent(out.resolve())
    report_stage("simulating")
    try:
        runs = run_sweep(problem, alphas, overrides, progress)
    except ValueError as exc:
        print(f"romsynth: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    report_stage("writing the data folder")
    with OutputFolder(out / "data", root=out, label=_out_label(out, args)) as folder:
        _keep_other_data(out / "data", folder.path)
        for run in runs:
            t = run.trajectory
            np.savez_compressed(
                folder.path / f"simulate_alpha_{run.alpha:g}.npz",
                t=t.t,
                x=t.x,
                h=t.h,
                tracking_error=t.tracking_error,
            )
        summary = [run.summary() for run in runs]
        (folder.path / "simulate.json").write_text(json.dumps(summary, indent=2) + "\n")
        exit_if_orphaned()
        folder.commit()
    for run in runs:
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


def _keep_other_data(old, new) -> None:
    """simulate replaces only its own files in data/ (certify's nominal.npz stays)."""
    import shutil

    if not old.is_dir():
        return
    for path in old.iterdir():
        if path.is_file() and not path.name.startswith("simulate"):
            shutil.copy2(path, new / path.name)


def _cmd_report(args: argparse.Namespace) -> int:
    from romsynth.core.limits import report_stage
    from romsynth.report.__main__ import main as report_main

    report_stage("writing the report")
    return report_main([args.folder] + (["--problem", args.problem] if args.problem else []))


def _floats(text: str, flag: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SystemExit(f"romsynth: error: {flag} expects comma-separated numbers") from None


def _cmd_schema(args: argparse.Namespace) -> int:
    if args.certificate:
        from romsynth.certificate.reader import certificate_json_schema

        sys.stdout.write(json.dumps(certificate_json_schema(), indent=2) + "\n")
        return EXIT_OK
    from romsynth.spec.schema import ProblemFile

    schema = ProblemFile.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "romsynth problem file"
    sys.stdout.write(json.dumps(schema, indent=2) + "\n")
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
    cert.add_argument("--no-validate", action="store_true", help="skip validation by simulation")
    cert.add_argument("--starts", type=int, default=24, help="validation starts sampled in W")
    cert.add_argument("--horizon", type=float, default=10.0, help="validation horizon (s)")
    cert.set_defaults(run=_cmd_certify)

    sim = sub.add_parser("simulate", help="simulate the closed loop for one or more alphas")
    sim.add_argument("problem", help="the problem file (YAML)")
    sim.add_argument("--alpha", help="comma-separated alphas, e.g. 2,1,0.5")
    sim.add_argument("--mu", type=float, help="override mu")
    sim.add_argument("--epsilon", type=float, help="override epsilon")
    sim.add_argument("--start", help="comma-separated FOM start state")
    sim.add_argument("--horizon", type=float, default=10.0, help="seconds (default 10)")
    sim.add_argument("--out", help="output folder (default reports/<name>/); writes data/")
    sim.add_argument("--json", action="store_true", help="one JSON line per run")
    sim.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    _add_limits(sim)
    sim.set_defaults(run=_cmd_simulate)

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

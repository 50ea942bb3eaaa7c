"""The code stage of a certify run: ``DIR/code/``, its check, and the certificate's record.

:func:`code_stage` takes the products of the certify run (the problem with its
synthesized interface and the ROM filter, ``run.context.problem`` and
``run.context.rom_filter``): nothing is rebuilt. It emits the code carrying the
certificate's digest, checks it against the 32-digit reference
(:func:`romsynth.emit.verify_emitted`), asks whether the certified ISSf margin survives
the code's rounding (:func:`margin_vs_rounding`) and returns the certificate with its
``code`` record.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from romsynth.certificate.records import Certificate
from romsynth.filters.rom import RomFilter
from romsynth.spec.problem import Problem

__all__ = ["code_stage", "margin_vs_rounding"]


def code_stage(
    folder: str | Path, problem: Problem, rom_filter: RomFilter, certificate: Certificate
) -> tuple[Certificate, bool]:
    """Write ``folder/code/`` and record its check in the certificate.

    Parameters
    ----------
    folder
        The certificate folder being written (``code/`` is created in it).
    problem
        The problem the certificate was built on, with its synthesized interface
        (``run.context.problem``).
    rom_filter
        Its ROM filter (``run.context.rom_filter``).
    certificate
        The certificate; its digest (everything but ``code``) is written into the code.

    Returns
    -------
    tuple[Certificate, bool]
        The certificate with its ``code`` record (the check, ``issf_margin_vs_rounding``,
        ``certificate_digest`` and every code file's SHA-256, see
        :mod:`romsynth.certificate.digest`), and whether the code computes what was
        certified (False only for a ``mismatch``).
    """
    from romsynth.certificate.digest import certificate_digest, code_files
    from romsynth.emit import emit, verify_emitted

    code_dir = Path(folder) / "code"
    digest = certificate_digest(json.loads(certificate.to_json()))
    emitted = emit(
        problem, rom_filter, code_dir, certificate=certificate, certificate_digest=digest
    )
    check = verify_emitted(emitted, problem, rom_filter)
    record = check.record()
    record["issf_margin_vs_rounding"] = margin_vs_rounding(problem, rom_filter, certificate, record)
    record["certificate_digest"] = digest
    record["files"] = code_files(code_dir)
    certificate = dataclasses.replace(certificate, code=record)
    if certificate_digest(json.loads(certificate.to_json())) != digest:  # the code is outside
        raise RuntimeError("the certificate digest changed when the code record was added")
    return certificate, check.status != "mismatch"


def margin_vs_rounding(
    problem: Problem, rom_filter: RomFilter, certificate: Certificate, record: dict
) -> dict[str, object]:
    """Does the certified ISSf margin a.kappa - b over Y_cbar survive the code's rounding?

    The code's kappa differs from the exact one by at most err = worst scaled error x
    scale (per component, measured), so a.kappa moves by at most sup ||a|| ||err||; the
    condition a.kappa > b survives rounding when the sound lower bound of the margin
    exceeds that (docs/method.md, section 2; interval bounds).

    Returns
    -------
    dict
        ``checked`` (False when the certificate has no region or the check no error),
        ``holds``, ``margin_lower_bound``, ``margin_sampled``, ``rounding_effect_bound``,
        ``label`` (``interval`` when proved, else ``sampled``) and ``detail``.
    """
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
        forms[0], box, region=region, alternatives=forms[1:], rel_tol=0.5, max_boxes=3000,
        time_limit=60,
    )  # fmt: skip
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
        "detail": _margin_detail(proved, margin, effect),
    }


def _margin_detail(proved: bool, margin, effect: float | None) -> str:
    if proved:
        return (
            f"inf over Y_cbar of a.kappa - b >= {margin.rigorous} > sup||a|| x kappa error = "
            f"{effect:.3g}"
        )
    return (
        f"not shown: the sound lower bound of the margin is {margin.rigorous} (sampled "
        f"{margin.sampled}), the rounding effect bound {effect}; the margin is too thin "
        "for the interval bound at this budget (smooth filters with sharp smoothing, "
        "e.g. softplus, have exponentially small margins where the filter is active)"
    )

"""The Strength table: how far each constraint goes below zero in Y against c.

A certificate may carry ``strength`` (``getattr(cert, "strength", None)``,
:class:`romsynth.certificate.subrecords.StrengthRecord`): a ``level`` (``strong``, ``weak``,
``vacuous``) and ``constraints``, each with ``name``, ``depth_lower`` <= -min_Y h_i <=
``depth_upper`` and an optional ``clearance`` (``radius``, ``clearance_radius``: the
radius the guarantee keeps at c). Without it the section is left out.
"""

from __future__ import annotations

from romsynth.report.doc import Block, Heading, Table, para
from romsynth.report.fmt import NONE, num
from romsynth.report.inputs import ReportInputs

__all__ = ["strength_section", "strength_rows"]


def _clearance(constraint) -> str:
    clearance = getattr(constraint, "clearance", None)
    if clearance is None:
        return NONE
    radius = getattr(clearance, "radius", None)
    kept = getattr(clearance, "clearance_radius", None)
    return f"{num(kept)} (of radius {num(radius)})"


def strength_rows(strength, c: str) -> tuple[tuple[str, ...], ...]:
    """(constraint, [lower, upper] depth of h over Y, c, clearance radius) per constraint.

    Parameters
    ----------
    strength
        The certificate's strength record.
    c
        The inflation c, as printed.

    Returns
    -------
    tuple of tuple of str
        One row per constraint.
    """
    return tuple(
        (
            str(k.name),
            f"[{num(k.depth_lower)}, {num(k.depth_upper)}]",
            c,
            _clearance(k),
        )
        for k in getattr(strength, "constraints", ()) or ()
    )


def strength_section(inputs: ReportInputs) -> list[Block]:
    """The Strength table, or nothing when the certificate has no strength record."""
    cert = inputs.certificate
    strength = getattr(cert, "strength", None)
    if strength is None:
        return []
    q = cert.constant("c")
    c = num(getattr(strength, "c", None if q is None else q.value))
    level = str(getattr(strength, "level", NONE))
    headers = ("constraint", "depth -min over Y of h_i [lower, upper]", "c", "clearance radius")
    return [
        Heading(2, "Strength", "strength"),
        para(
            f"Strength of the guarantee (the certificate's level): {level}. Depth: how far "
            "each h_i goes below zero in Y, enclosed as [lower, upper], against the certified "
            "inflation c (h >= -c); clearance radius: the radius of an obstacle the guarantee "
            "still keeps clear at c (- when c reaches its centre or the shape is not known)."
        ),
        Table(headers, strength_rows(strength, c), frozenset({1, 2, 3})),
    ]

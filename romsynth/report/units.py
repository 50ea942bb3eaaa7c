"""Axis labels with the units the problem declares (``problem.units``), and nothing else.

A name with a declared unit is labelled ``"y1 (m)"``; without one it is the plain name
(``"y1"``): the report never invents a unit. Rates (alpha, lambda) are 1/time: they show
``1/s`` only when the time ``t`` has a declared unit.
"""

from __future__ import annotations

__all__ = ["unit_of", "axis_label", "rate_label", "time_label", "units_sentence"]


def unit_of(problem: object | None, name: str) -> str | None:
    """The unit the problem declares for ``name`` (``t`` or a state name), or None.

    Parameters
    ----------
    problem
        A :class:`romsynth.spec.problem.Problem`, or None when the report has no problem.
    name
        ``t`` or a FOM or ROM state name.

    Returns
    -------
    str or None
        The declared unit text; None when the problem is absent or declares none.
    """
    unit = getattr(problem, "unit", None)
    return unit(name) if callable(unit) else None


def axis_label(name: str, problem: object | None, text: str | None = None) -> str:
    """``text`` (default ``name``) with the declared unit of ``name``: ``"y1 (m)"`` or ``"y1"``.

    Parameters
    ----------
    name
        The name whose unit is looked up (``t`` or a state name).
    problem
        The problem, or None.
    text
        What the label says before the unit (default: ``name``).

    Returns
    -------
    str
        The label.
    """
    label = name if text is None else text
    unit = unit_of(problem, name)
    return label if unit is None else f"{label} ({unit})"


def time_label(problem: object | None) -> str:
    """The time axis: ``"t (s)"`` when ``t`` has a declared unit, else ``"t"``."""
    return axis_label("t", problem)


def rate_label(name: str, problem: object | None) -> str:
    """A rate (alpha, lambda: 1/time): ``"alpha (1/s)"`` when the time unit is declared."""
    unit = unit_of(problem, "t")
    return name if unit is None else f"{name} (1/{unit})"


def units_sentence(problem: object | None) -> str:
    """One sentence on the axis units of the figures.

    Parameters
    ----------
    problem
        The problem, or None (the problem file was not read).

    Returns
    -------
    str
        Which units the figures show, and that undeclared quantities carry none.
    """
    if problem is None:
        return "Axes carry no units: the problem file was not read."
    declared = tuple(getattr(problem, "units", ()) or ())
    if not declared:
        return "The problem declares no units (its 'units' field), so the axes show none."
    listed = ", ".join(f"{name} in {unit}" for name, unit in declared)
    return (
        f"Axis units are the problem's declared ones ({listed}); a quantity without a "
        "declared unit is shown without one."
    )

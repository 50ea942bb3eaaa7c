"""The figures' shared canvas: matplotlib's Agg figure (headless, no pyplot state), the
report's fixed style, its colours and the PNG bytes."""

from __future__ import annotations

import io

import numpy as np
from matplotlib import rc_context
from matplotlib.figure import Figure as MplFigure

from romsynth.report.inputs import ReportInputs

__all__ = [
    "STYLE",
    "OBSTACLE",
    "COLORS",
    "canvas",
    "draw",
    "legend_outside",
    "constant",
    "neg",
    "carries_information",
]

STYLE = {
    "font.size": 9,
    "axes.titlesize": 9,
    "legend.fontsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "lines.linewidth": 1.5,
    "savefig.dpi": 110,
}
OBSTACLE = "#d62728"
COLORS = ("#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")


def canvas(width: float = 7.2, height: float = 4.2, ncols: int = 1):
    """A figure with ``ncols`` axes in one row (constrained layout)."""
    fig = MplFigure(figsize=(width, height), layout="constrained")
    axes = fig.subplots(1, ncols)
    return fig, axes


def _png(fig: MplFigure) -> bytes:
    buffer = io.BytesIO()
    # tight: an equal-aspect plane beside an outside legend would clip its y label otherwise
    fig.savefig(buffer, format="png", metadata={"Software": None}, bbox_inches="tight")
    return buffer.getvalue()


def draw(build, *args) -> bytes:
    """Run a drawing function under the report's fixed style and return the PNG."""
    with rc_context(STYLE):
        return _png(build(*args))


def legend_outside(ax, handles=None) -> None:
    """The legend right of the axes, inside the figure (constrained layout makes room)."""
    if handles is None:
        handles, _ = ax.get_legend_handles_labels()
    ax.figure.legend(handles=handles, loc="outside right upper")


def constant(inputs: ReportInputs, name: str) -> float | None:
    """The certificate's constant ``name`` as a float, None when absent."""
    q = inputs.certificate.constant(name)
    return None if q is None or q.value is None else float(q.value)


def neg(c: float) -> str:
    """-c for a legend (``0``, not ``-0``)."""
    return "0" if c == 0 else f"{-c:.4g}"


def carries_information(*series: np.ndarray | None) -> bool:
    """Whether any of the series varies (a plot of constants only says nothing).

    Parameters
    ----------
    series
        Arrays (None ones are ignored).

    Returns
    -------
    bool
        True when some finite series takes more than one value.
    """
    for values in series:
        if values is None:
            continue
        finite = np.asarray(values, float)
        finite = finite[np.isfinite(finite)]
        if finite.size > 1 and np.ptp(finite) > 0:
            return True
    return False

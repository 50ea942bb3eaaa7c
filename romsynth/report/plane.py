"""The ROM plane: the workspace Y, the obstacles to scale, the guaranteed region
{h >= -c}, a slice of the start set W, the nominal run and the validation runs.

W = {B + c >= 0} intersected with Omega_beta lives in (y, z); it is drawn only as a slice:
at z = 0 (V = 0) it is {y in Y : h(y) >= -c}, the guaranteed region itself, and at the
largest error of Omega_beta (V(z) = beta) it is {y in Y : h(y) >= beta/mu - c}.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure as MplFigure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Rectangle

from romsynth.report.canvas import COLORS, OBSTACLE, canvas, constant, draw, legend_outside
from romsynth.report.doc import Figure
from romsynth.report.geometry import Scene
from romsynth.report.inputs import ReportInputs, ValidationRuns

__all__ = ["draw_scene", "trajectory_figure", "w_slice_level", "GUARANTEED"]

GUARANTEED = "#2ca02c"
SAMPLED = "#ff7f0e"


def _grid(scene: Scene, size: int = 400):
    (x0, x1), (y0, y1) = scene.box
    return np.meshgrid(np.linspace(x0, x1, size), np.linspace(y0, y1, size))


def _draw_discs(ax, scene: Scene, c: float | None, single: bool) -> list:
    handles = []
    for i, d in enumerate(scene.discs):
        face = OBSTACLE if d.keep_out else "none"
        ax.add_patch(Circle(d.centre, d.radius, facecolor=face, alpha=0.3, edgecolor="none"))
        ax.add_patch(Circle(d.centre, d.radius, fill=False, edgecolor=OBSTACLE, lw=1.2))
        if i == 0:
            text = "obstacle (h_i < 0)" if d.keep_out else "keep-in boundary h_i = 0"
            handles.append(Line2D([], [], color=OBSTACLE, lw=6, alpha=0.4, label=text))
        if single and c is not None and c > 0:
            inflated = d.inflated_radius(c)
            if inflated is not None:
                ax.add_patch(Circle(d.centre, inflated, fill=False, ls="--", edgecolor="k"))
    if single and c is not None and c > 0:
        handles.append(Line2D([], [], color="k", ls="--", label=f"h = -c (c = {c:.4g})"))
    elif single and c == 0:
        handles.append(Line2D([], [], color="none", label="c = 0: h = -c is h = 0"))
    return handles


def _draw_contours(ax, scene: Scene, c: float | None) -> list:
    handles = []
    if scene.contours:
        u, v = _grid(scene)
        for _, field in scene.contours:
            ax.contour(u, v, field(u, v), levels=[0.0], colors=[OBSTACLE], linewidths=1.2)
        handles.append(Line2D([], [], color=OBSTACLE, label="constraint h_i = 0"))
    if scene.barrier is not None:
        u, v = _grid(scene)
        values = scene.barrier(u, v)
        ax.contour(u, v, values, levels=[0.0], colors=["0.3"], linewidths=0.9, linestyles="-.")
        handles.append(Line2D([], [], color="0.3", ls="-.", label="combined h = 0"))
        if c is not None and c > 0:
            ax.contour(u, v, values, levels=[-c], colors=["k"], linewidths=1.0, linestyles="--")
            handles.append(Line2D([], [], color="k", ls="--", label=f"h = -c (c = {c:.4g})"))
    return handles


def _h_values(scene: Scene):
    """The grid and the combined h on it (masked where undefined), or None."""
    if scene.h is None:
        return None
    u, v = _grid(scene)
    values = np.ma.masked_invalid(np.asarray(scene.h(u, v), float))
    if values.count() == 0:
        return None
    return u, v, values


def _shade_guaranteed(ax, scene: Scene, c: float | None) -> list:
    """Shade {y in Y : h(y) >= -c}: where the certificate keeps pi(x)."""
    grid = _h_values(scene) if c is not None else None
    if grid is None:
        return []
    u, v, values = grid
    top = float(values.max())
    if top < -c:
        return []
    ax.contourf(u, v, values, levels=[-c, top + 1.0], colors=[GUARANTEED], alpha=0.12)
    label = f"guaranteed region h >= -c (c = {c:.4g}), in Y"
    return [Patch(facecolor=GUARANTEED, alpha=0.25, label=label)]


def w_slice_level(c: float | None, beta: float | None, mu: float | None) -> float | None:
    """The level of h bounding W's slice at V(z) = beta: beta/mu - c (None without them)."""
    if c is None or beta is None or mu is None or mu <= 0:
        return None
    return beta / mu - c


def _draw_w_slice(ax, scene: Scene, level: float | None) -> list:
    """The slice of W at V(z) = beta: {h >= beta/mu - c} (every error of Omega_beta)."""
    grid = _h_values(scene) if level is not None else None
    if grid is None:
        return []
    u, v, values = grid
    if not float(values.min()) < level < float(values.max()):
        return []
    ax.contour(u, v, values, levels=[level], colors=["k"], linewidths=0.9, linestyles=":")
    text = f"slice of W at V(z) = beta: h = beta/mu - c = {level:.4g}"
    return [Line2D([], [], color="k", ls=":", lw=0.9, label=text)]


def _draw_start(ax, scene: Scene) -> list:
    handles = []
    if scene.start is not None:
        ax.plot(*scene.start, marker="o", color="k", ms=6, ls="none", zorder=5)
        handles.append(Line2D([], [], marker="o", color="k", ls="none", label="start pi(x0)"))
    if scene.start_box is not None:
        (a0, a1), (b0, b1) = scene.start_box
        ax.add_patch(Rectangle((a0, b0), a1 - a0, b1 - b0, fill=False, edgecolor="k"))
        handles.append(Line2D([], [], color="k", label="start box"))
    return handles


def draw_scene(ax, scene: Scene, c: float | None, w_level: float | None = None) -> list:
    """Y, the obstacles, h = -c, the guaranteed region, W's slice and the start; handles."""
    (x0, x1), (y0, y1) = scene.box
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls=":", edgecolor="0.4"))
    handles = [Line2D([], [], color="0.4", ls=":", label="workspace Y")]
    handles += _shade_guaranteed(ax, scene, c)
    handles += _draw_discs(ax, scene, c, scene.barrier is None)
    handles += _draw_contours(ax, scene, c)
    handles += _draw_w_slice(ax, scene, w_level)
    handles += _draw_start(ax, scene)
    pad = 0.03 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(scene.labels[0])
    ax.set_ylabel(scene.labels[1])
    return handles


def _draw_validation(ax, runs: ValidationRuns | None) -> list:
    """The validation runs: continuous-time ones blue, sampled (ZOH) ones orange."""
    if runs is None or runs.y.shape[1] != 2:
        return []
    kinds: dict[bool, int] = {}
    for index, y in runs.curves():
        sampled = bool(runs.sampled[index])
        color = SAMPLED if sampled else COLORS[0]
        ax.plot(y[:, 0], y[:, 1], color=color, lw=0.7, alpha=0.45, zorder=2)
        kinds[sampled] = kinds.get(sampled, 0) + 1
        if runs.left[index]:
            ax.plot(*y[-1], marker="x", color="k", ms=4, ls="none", zorder=4)
    handles = []
    for sampled, count in sorted(kinds.items()):
        kind = f"sampled (ZOH at T = {runs.sample_time:g} s)" if sampled else "continuous time"
        label = f"validation runs, {kind} ({count})"
        handles.append(Line2D([], [], color=SAMPLED if sampled else COLORS[0], lw=1, label=label))
    if runs.left.any():
        handles.append(Line2D([], [], marker="x", color="k", ls="none", label="run left Y"))
    return handles


def _trajectory_plot(scene: Scene, levels, x: np.ndarray | None, runs) -> MplFigure:
    fig, ax = canvas(7.8, 4.8)
    handles = draw_scene(ax, scene, *levels)
    handles += _draw_validation(ax, runs)
    if x is not None:
        y = scene.project(x)
        (line,) = ax.plot(y[:, 0], y[:, 1], color="k", lw=1.6, label="pi(x(t)), nominal run")
        handles.append(line)
    ax.set_title("ROM plane: the runs, the guaranteed region, obstacles to scale")
    legend_outside(ax, handles)
    return fig


def _validation_caption(inputs: ReportInputs) -> str:
    runs = inputs.validation_runs
    if runs is None:
        return f" The validation runs are not drawn: {inputs.validation_note}."
    if runs.y.shape[1] != 2:
        return " The validation runs are not drawn: their y is not planar."
    return (
        " Thin lines: the validation runs of data/validation.npz (blue: continuous time, "
        "orange: the sampled loop under zero-order hold; x: where a run left Y and was stopped)."
    )


def _trajectory_caption(inputs: ReportInputs, c, level, x) -> str:
    caption = (
        "Obstacles (h_i < 0) filled, to scale (equal axes); green: the guaranteed region "
        "{y in Y : h(y) >= -c} (the guarantee is h(pi(x(t))) >= -c, dashed h = -c beside "
        "h = 0); dotted box: the workspace Y (the guarantee holds while pi(x) stays in Y). "
        "W lives in (y, z) and is shown only as slices: at z = 0 its slice is the green region."
    )
    if level is not None:
        caption += (
            " Dotted curve (where it falls inside Y): its slice at V(z) = beta, "
            "h = beta/mu - c, the starts in W for every error z in Omega_beta."
        )
    if c is None:
        caption += " The certificate has no c (not certified): no guaranteed region is drawn."
    caption += _validation_caption(inputs)
    if x is None:
        caption += f" The nominal run is not drawn: {inputs.nominal_note}."
    else:
        caption += " Black: pi(x(t)) of data/nominal.npz."
    return caption


def trajectory_figure(inputs: ReportInputs, scene: Scene | str) -> Figure:
    """The ROM plane with the runs, the guaranteed region, W's slice, Y and the start."""
    title = "Trajectories in the ROM plane"
    if isinstance(scene, str):
        return Figure("trajectory", title, "", missing=scene)
    c = constant(inputs, "c")
    level = w_slice_level(c, constant(inputs, "beta"), constant(inputs, "mu"))
    x = inputs.nominal.get("x") if inputs.nominal is not None else None
    caption = _trajectory_caption(inputs, c, level, x)
    png = draw(_trajectory_plot, scene, (c, level), x, inputs.validation_runs)
    return Figure("trajectory", title, caption, png)

"""The report's figures (matplotlib's Agg canvas: headless, no pyplot state).

Each function returns a :class:`~romsynth.report.doc.Figure`: the PNG bytes, or no bytes
and the reason (``no simulation data ...``) when its data are absent, or no bytes and why
it is left out (``omitted``) when it would carry no information (a constant series, a
sweep of zeros). Nothing is simulated or re-derived here: trajectories come from the data
files, curves are the certificate's formulas evaluated on its own constants, the geometry
is read off the declared constraints. Axes carry the problem's declared units only
(:mod:`romsynth.report.units`).
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure as MplFigure

from romsynth.report.canvas import (
    COLORS,
    OBSTACLE,
    canvas,
    carries_information,
    constant,
    draw,
    legend_outside,
    neg,
)
from romsynth.report.doc import Figure
from romsynth.report.geometry import Scene
from romsynth.report.inputs import ReportInputs
from romsynth.report.plane import draw_scene, trajectory_figure
from romsynth.report.units import rate_label, time_label

__all__ = [
    "trajectory_figure",
    "barrier_figure",
    "lemma1_figure",
    "frontier_figure",
    "sweep_figure",
    "alpha_c_figure",
    "alpha_runs_figure",
    "SIMULATE_HINT",
    "SWEEP_ZERO",
]

SIMULATE_HINT = "romsynth simulate PROBLEM --alpha 2,1,0.5 --out DIR"
SWEEP_ZERO = "gamma is 0 at every lambda: the disturbance w vanishes, so no sweep figure"


def _problem(inputs: ReportInputs):
    return inputs.problem.problem


# ------------------------------------------------------------------------------ time plots
def _barrier_plot(t, h, B, c: float | None, problem) -> MplFigure:
    fig, ax = canvas()
    ax.plot(t, h, color=COLORS[0], label="h(pi(x(t)))")
    if B is not None:
        ax.plot(t, B, color=COLORS[1], ls="--", label="B(x(t)) = h - V/mu")
    ax.axhline(0.0, color="0.5", lw=0.8)
    if c is not None:
        ax.axhline(-c, color=OBSTACLE, ls="--", lw=1.2, label=f"-c = {neg(c)}")
    ax.set_xlabel(time_label(problem))
    ax.set_ylabel("h, B")
    ax.set_title("Barrier along the nominal run (guarantee: h >= -c)")
    legend_outside(ax)
    return fig


def barrier_figure(inputs: ReportInputs) -> Figure:
    """h(pi(x(t))) and B(x(t)) against time, with the -c line."""
    title = "h and B along the nominal run"
    n = inputs.nominal
    if n is None or n.get("h") is None:
        return Figure("barrier", title, "", missing=inputs.nominal_note or "no simulation data")
    c = constant(inputs, "c")
    caption = (
        "h(pi(x(t))) and B(x(t)) = h - V/mu from data/nominal.npz, with the certified "
        "lower bound -c (red dashed). B may go below 0 without a violation: the guarantee is "
        "on h."
    )
    if n.get("B") is None:
        caption += " The data carry no B."
    if not carries_information(n.get("h"), n.get("B")):
        why = "h and B are constant along the nominal run, so no figure of them"
        return Figure("barrier", title, "", missing=why, omitted=True)
    png = draw(_barrier_plot, n.get("t"), n.get("h"), n.get("B"), c, _problem(inputs))
    return Figure("barrier", title, caption, png)


def _lemma1_plot(t, err, bound, problem) -> MplFigure:
    fig, ax = canvas()
    ax.plot(t, err, color=COLORS[0], label="||psi(x) - kappa(pi(x))||")
    if bound is not None:
        ax.plot(t, bound, color=OBSTACLE, ls="--", label="Lemma 1 bound")
    values = np.concatenate([err, bound if bound is not None else err])
    positive = values[values > 0]
    if positive.size and positive.max() / max(positive.min(), 1e-300) > 1e3:
        ax.set_yscale("log")
        ax.set_ylim(max(positive.min(), positive.max() * 1e-12), positive.max() * 3)
    ax.set_xlabel(time_label(problem))
    ax.set_ylabel("velocity (tracking) error")
    ax.set_title("Tracking error against Lemma 1")
    legend_outside(ax)
    return fig


def lemma1_figure(inputs: ReportInputs) -> Figure:
    """The tracking error ||psi - kappa|| against the Lemma 1 bound."""
    title = "Tracking error and the Lemma 1 bound"
    n = inputs.nominal
    if n is None or n.get("tracking_error") is None:
        return Figure("lemma1", title, "", missing=inputs.nominal_note or "no simulation data")
    caption = (
        "||psi(x(t)) - kappa(pi(x(t)))|| of data/nominal.npz against Lemma 1: "
        "sqrt(V(x0)/rho e^(-lambda t) + iota/(lambda rho)) (field lemma1_bound). On a log "
        "scale, values many decades below the start are at the integration tolerance of the "
        "run (numerical noise, not a violation of the lemma; the data do not record the "
        "tolerance)."
    )
    bound = n.get("lemma1_bound")
    if bound is None:
        caption += " The data carry no lemma1_bound."
    if not carries_information(n.get("tracking_error"), bound):
        why = "the tracking error and its bound are constant, so no figure of them"
        return Figure("lemma1", title, "", missing=why, omitted=True)
    png = draw(_lemma1_plot, n.get("t"), n.get("tracking_error"), bound, _problem(inputs))
    return Figure("lemma1", title, caption, png)


# ------------------------------------------------------------------------------ gain frontier
def _frontier_plot(lam, rho, eps, alpha, mu, alpha_max, problem) -> MplFigure:
    fig, ax = canvas()
    a = np.linspace(0.0, lam, 200)
    frontier = 4 * rho * (lam - a) / eps
    label = (
        "mu_max = 4 rho (lambda - alpha)/eps\n"
        f"(lambda = {lam:.6g}, rho = {rho:.4g}, eps = {eps:.4g})"
    )
    ax.plot(a, frontier, color=COLORS[0], label=label)
    ax.fill_between(a, 0, frontier, color=COLORS[0], alpha=0.12, label="gain condition holds")
    if mu is not None:
        ax.plot(
            [alpha],
            [mu],
            marker="*",
            ms=12,
            color=OBSTACLE,
            ls="none",
            label=f"chosen (alpha, mu) = ({alpha:.4g}, {mu:.4g})",
        )
        if alpha_max is not None and alpha_max > alpha:
            ax.plot(
                [alpha, alpha_max],
                [mu, mu],
                color=OBSTACLE,
                ls=":",
                lw=1.0,
                label=f"alpha_max = {alpha_max:.4g} at this mu",
            )
    else:
        ax.axvline(alpha, color=OBSTACLE, ls="--", label=f"declared alpha = {alpha:.4g}")
    ax.set_xlim(0, lam * 1.05)
    ax.set_ylim(0, max(4 * rho * lam / eps, mu or 0) * 1.1)
    ax.set_xlabel(rate_label("alpha", problem))
    ax.set_ylabel("mu")
    ax.set_title("Gain condition of Theorem 2, eq. (gain-conditions)")
    legend_outside(ax)
    return fig


def frontier_figure(inputs: ReportInputs) -> Figure:
    """The alpha-mu frontier mu <= 4 rho (lambda - alpha)/eps with the chosen point."""
    title = "Gain condition: the alpha-mu frontier"
    values = {n: constant(inputs, n) for n in ("lambda", "rho", "epsilon", "alpha", "mu")}
    absent = [n for n in ("lambda", "rho", "epsilon", "alpha") if values[n] is None]
    if absent or values["lambda"] <= 0:
        why = ", ".join(absent) if absent else "lambda <= 0"
        return Figure("frontier", title, "", missing=f"the certificate has no {why}")
    caption = (
        "Eq. (gain-conditions): lambda >= alpha + eps mu / (4 rho), i.e. mu <= "
        "4 rho (lambda - alpha)/eps (shaded), with the certificate's lambda, rho, eps and the "
        "chosen (alpha, mu)."
    )
    png = draw(
        _frontier_plot,
        values["lambda"],
        values["rho"],
        values["epsilon"],
        values["alpha"],
        values["mu"],
        constant(inputs, "alpha_max"),
        _problem(inputs),
    )
    return Figure("frontier", title, caption, png)


# ------------------------------------------------------------------------------ lambda sweep
def _sweep_plot(sweep, chosen: float | None, problem) -> MplFigure:
    fig, ax = canvas()
    answered = [s for s in sweep if s.gamma is not None]
    gammas = np.array([float(s.gamma) for s in answered]) if answered else np.array([])
    positive = gammas[gammas > 0]
    use_log = positive.size > 0 and positive.max() / positive.min() > 100
    groups = (
        (True, "o", COLORS[0], "exact check passed"),
        (False, "x", OBSTACLE, "exact check failed"),
    )
    for checked, marker, color, label in groups:
        pts = [(s.decay, s.gamma) for s in answered if s.checked is checked]
        if pts:
            lam, gam = zip(*pts, strict=True)
            ax.plot(lam, gam, marker=marker, ls="none", color=color, ms=5, label=label)
    silent = [s.decay for s in sweep if s.gamma is None]
    if silent:
        base = 0.0
        ax.plot(
            silent,
            [base] * len(silent),
            marker="v",
            ls="none",
            color="0.4",
            label="no answer (infeasible or solver failure)",
        )
    if chosen is not None:
        ax.axvline(chosen, color="k", ls="--", lw=1.0, label=f"chosen lambda = {chosen:.6g}")
    if use_log:  # symlog: zeros stay on the axis, the rest on a log scale
        linthresh = 10 ** math.floor(math.log10(positive.min()))
        ax.set_yscale("symlog", linthresh=linthresh)
        ax.set_ylim(-0.5 * linthresh, positive.max() * 3)
    ax.set_xlabel(rate_label("lambda", problem))
    ax.set_ylabel("gamma")
    ax.set_title("Decay LMI swept over lambda: the solver's gamma")
    legend_outside(ax)
    return fig


def sweep_figure(inputs: ReportInputs) -> Figure:
    """gamma against lambda from the sweep, checked and failed answers marked."""
    title = "LMI sweep: gamma against lambda"
    sweep = [s for s in inputs.certificate.sweep if s.decay is not None]
    if not sweep:
        return Figure("sweep", title, "", missing="the certificate records no lambda sweep")
    caption = (
        "Every trial lambda of the decay LMI [[A'P + PA + lambda P, PE], [E'P, -gamma I]] <= 0: "
        "the solver's gamma; circles passed the exact rational re-check, crosses failed it "
        "(the solver's status never decides). Dashed: the lambda of the certificate."
    )
    if all(s.gamma == 0 for s in sweep):
        return Figure("sweep", title, "", missing=SWEEP_ZERO, omitted=True)
    png = draw(_sweep_plot, sweep, constant(inputs, "lambda"), _problem(inputs))
    return Figure("sweep", title, caption, png)


# ------------------------------------------------------------------------------ alpha sweep
def _alpha_c_plot(runs, own: tuple[float, float | None], problem) -> MplFigure:
    fig, (left, right) = canvas(8.4, 3.8, ncols=2)
    alphas = [r.alpha for r in runs]
    cs = [r.summary.get("c") for r in runs]
    cert = [(a, c) for a, c in zip(alphas, cs, strict=True) if c is not None]
    if cert:
        left.plot(*zip(*cert, strict=True), marker="o", color=COLORS[0], label="certified c")
    bad = [a for a, c in zip(alphas, cs, strict=True) if c is None]
    if bad:  # at the bottom of the axes: a missing c has no value
        left.plot(
            bad,
            [0.04] * len(bad),
            marker="x",
            ls="none",
            color=OBSTACLE,
            ms=8,
            transform=left.get_xaxis_transform(),
            label="not certified (no c)",
        )
    if own[1] is not None:
        left.plot(
            [own[0]], [own[1]], marker="*", ms=12, ls="none", color="k", label="this certificate"
        )
    left.set_xlabel(rate_label("alpha", problem))
    left.set_ylabel("inflation c")
    left.set_title("c against alpha")
    left.legend(loc="best")
    mins = [float(r.summary.get("min_h", math.nan)) for r in runs]
    right.plot(alphas, mins, marker="o", color=COLORS[1], label="simulated min h")
    unsafe = [(a, m) for a, m in zip(alphas, mins, strict=True) if m < 0]
    if unsafe:
        right.plot(
            *zip(*unsafe, strict=True),
            marker="o",
            ls="none",
            color=OBSTACLE,
            label="unsafe run (min h < 0)",
        )
    if cert:
        a, c = zip(*cert, strict=True)
        right.plot(
            a,
            [-v for v in c],
            marker="_",
            ms=14,
            mew=2,
            ls="none",
            color=OBSTACLE,
            label="certified bound -c",
        )
    right.axhline(0.0, color="0.5", lw=0.8)
    right.set_xlabel(rate_label("alpha", problem))
    right.set_ylabel("min over t of h(pi(x(t)))")
    right.set_title("simulated min h (romsynth simulate)")
    right.legend(loc="best")
    return fig


def alpha_c_figure(inputs: ReportInputs) -> Figure:
    """c against alpha beside the simulated min h, from data/simulate.json."""
    title = "Inflation c and simulated min h against alpha"
    if not inputs.runs:
        missing = f"{inputs.runs_note}; produce it with `{SIMULATE_HINT}`"
        return Figure("alpha_c", title, "", missing=missing)
    caption = (
        "From data/simulate.json: for each alpha the problem was certified anew and simulated "
        "from the start (romsynth simulate). Left: the certified inflation c (crosses: not "
        "certified at that alpha). Right: the simulated min h with the certified bound -c."
    )
    own = (constant(inputs, "alpha"), constant(inputs, "c"))
    return Figure(
        "alpha_c", title, caption, draw(_alpha_c_plot, inputs.runs, own, _problem(inputs))
    )


def _alpha_runs_plot(runs, scene: Scene, c: float | None, problem) -> MplFigure:
    fig, (left, right) = canvas(10.0, 4.0, ncols=2)
    handles = draw_scene(left, scene, c)
    for i, run in enumerate(runs):
        color = COLORS[i % len(COLORS)]
        y = scene.project(run.arrays["x"])
        (line,) = left.plot(y[:, 0], y[:, 1], color=color, label=f"alpha = {run.alpha:g}")
        handles.append(line)
        right.plot(
            run.arrays["t"],
            run.arrays["tracking_error"],
            color=color,
            label=f"alpha = {run.alpha:g}",
        )
    left.set_title("position (ROM plane)")
    left.legend(handles=handles, loc="best", fontsize=7)
    right.set_xlabel(time_label(problem))
    right.set_ylabel("||psi(x) - kappa(pi(x))||")
    right.set_title("velocity error")
    right.legend(loc="best")
    return fig


def alpha_runs_figure(inputs: ReportInputs, scene: Scene | str) -> Figure:
    """The alpha sweep's trajectories and velocity errors (the paper's Fig. 2 layout)."""
    title = "Alpha sweep: trajectories and velocity errors (paper's Fig. 2 layout)"
    runs = [r for r in inputs.runs if r.arrays is not None]
    if not runs:
        note = inputs.runs_note or "no simulate_alpha_<alpha>.npz file"
        return Figure("alpha_runs", title, "", missing=f"{note}; produce it with `{SIMULATE_HINT}`")
    if isinstance(scene, str):
        return Figure("alpha_runs", title, "", missing=scene)
    caption = (
        "Left: pi(x(t)) for each alpha of data/simulate_alpha_<alpha>.npz with the obstacles "
        "to scale (dashed: h = -c of this certificate). Right: ||psi(x) - kappa(pi(x))||; "
        "each run has its own certificate (see the previous figure)."
    )
    png = draw(_alpha_runs_plot, runs, scene, constant(inputs, "c"), _problem(inputs))
    return Figure("alpha_runs", title, caption, png)

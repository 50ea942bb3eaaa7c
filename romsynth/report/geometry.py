"""The ROM plane as declared: workspace box, obstacles, the start, the projection pi.

A constraint h = k ((y1 - a)^2 + (y2 - b)^2 - r^2) (a quadratic with equal squared terms
and no cross term) is recognised symbolically as a disc of centre (a, b) and radius r:
an obstacle (k > 0) or a keep-in region (k < 0). Any other constraint is drawn as its
contour h = 0. Reading these off the declared expressions is typesetting, not analysis.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp

from romsynth.report.mathtext import to_plain
from romsynth.report.units import axis_label, unit_of

__all__ = ["Disc", "Scene", "disc_of", "build_scene", "plane_labels"]

Field = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Disc:
    """h = k ((y1 - a)^2 + (y2 - b)^2 - r^2): a disc, kept out when k > 0."""

    name: str
    centre: tuple[float, float]
    radius: float
    scale: float  # k

    @property
    def keep_out(self) -> bool:
        return self.scale > 0

    def inflated_radius(self, c: float) -> float | None:
        """Radius of {h = -c}; None when the level set is empty (c swallows the disc)."""
        r2 = self.radius**2 - c / self.scale
        return math.sqrt(r2) if r2 > 0 else None


@dataclass(frozen=True)
class Scene:
    """Everything the planar figures draw, in ROM coordinates."""

    labels: tuple[str, str]
    box: tuple[tuple[float, float], tuple[float, float]]
    discs: tuple[Disc, ...]
    contours: tuple[tuple[str, Field], ...]  # constraints that are not discs: h_i = 0
    barrier: Field | None  # the combined h, for the h = -c contour (several constraints)
    start: tuple[float, float] | None
    start_box: tuple[tuple[float, float], tuple[float, float]] | None
    project: Callable[[np.ndarray], np.ndarray]  # FOM states (T, N) -> (T, 2)
    h: Field | None = None  # the combined h (the single constraint when one) over the plane


def disc_of(name: str, h: sp.Expr, y: tuple[sp.Symbol, sp.Symbol]) -> Disc | None:
    """The disc of a quadratic constraint, or None when h is not of that form."""
    if h.free_symbols - set(y):
        return None
    try:
        poly = sp.Poly(sp.expand(h), *y)
    except sp.PolynomialError:
        return None
    if poly.total_degree() != 2:
        return None
    coeff = {m: poly.coeff_monomial(m) for m in ((2, 0), (0, 2), (1, 1), (1, 0), (0, 1), (0, 0))}
    k = coeff[(2, 0)]
    if k == 0 or coeff[(0, 2)] != k or coeff[(1, 1)] != 0 or not k.is_number:
        return None
    a, b = -coeff[(1, 0)] / (2 * k), -coeff[(0, 1)] / (2 * k)
    r2 = a**2 + b**2 - coeff[(0, 0)] / k
    if not r2.is_number or not r2 > 0:
        return None
    return Disc(name, (float(a), float(b)), float(sp.sqrt(r2)), float(k))


def _field(expr: sp.Expr, y: tuple[sp.Symbol, ...]) -> Field:
    func = sp.lambdify(y, expr, "numpy", dummify=True)

    def evaluate(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            return np.broadcast_to(np.asarray(func(u, v), float), np.shape(u))

    return evaluate


def _projection(problem) -> Callable[[np.ndarray], np.ndarray]:
    func = sp.lambdify(
        problem.fom.states, list(problem.rom.state_projection), "numpy", dummify=True
    )

    def project(X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, float))
        cols = func(*X.T)
        return np.column_stack([np.broadcast_to(np.asarray(c, float), X.shape[:1]) for c in cols])

    return project


def _start(problem, project) -> tuple[tuple[float, float] | None, tuple | None]:
    start = problem.start
    if start.point is not None:
        y = project(np.array([[float(v) for v in start.point]]))[0]
        return (float(y[0]), float(y[1])), None
    index = {s: i for i, s in enumerate(problem.fom.states)}
    pi = problem.rom.state_projection
    if start.box is None or not all(e in index for e in pi):
        return None, None  # the image of a box under a nonlinear pi is not drawn
    box = tuple((float(start.box[index[e]][0]), float(start.box[index[e]][1])) for e in pi)
    return None, box


def plane_labels(problem) -> tuple[str, ...]:
    """The ROM axes, ``"y1 = px (m)"``: the unit of y_i, else of the FOM state pi_i is.

    Parameters
    ----------
    problem
        The problem (:class:`romsynth.spec.problem.Problem`).

    Returns
    -------
    tuple of str
        One label per ROM state, with a unit only where the problem declares one.
    """
    labels = []
    for s, e in zip(problem.rom.states, problem.rom.state_projection, strict=True):
        name = str(s)
        if unit_of(problem, name) is None and isinstance(e, sp.Symbol):
            name = str(e)  # y1 = px: px's declared unit is y1's
        labels.append(axis_label(name, problem, f"{s} = {to_plain(e)}"))
    return tuple(labels)


def build_scene(problem, model) -> Scene | str:
    """The planar scene of a problem, or the reason there is none (a ROM that is not planar)."""
    y = problem.rom.states
    if len(y) != 2:
        return f"the ROM state has dimension {len(y)}: the planar figures need dimension 2"
    labels = plane_labels(problem)
    ws = problem.certificate.workspace
    box = tuple((float(lo), float(hi)) for lo, hi in zip(ws.lower, ws.upper, strict=True))
    discs, contours = [], []
    for c in problem.safety.constraints:
        disc = disc_of(c.name, c.h, y)
        if disc is None:
            contours.append((c.name, _field(c.h, y)))
        else:
            discs.append(disc)
    several = len(problem.safety.constraints) > 1
    barrier = _field(model.barrier.h, y) if several or contours else None
    project = _projection(problem)
    start, start_box = _start(problem, project)
    scene = Scene(labels, box, tuple(discs), tuple(contours), barrier, start, start_box, project)
    return _with_h(scene, model.barrier.h, y)


def _with_h(scene: Scene, h: sp.Expr, y: tuple[sp.Symbol, ...]) -> Scene:
    """The scene with the combined h as a field (None when it depends on more than y)."""
    from dataclasses import replace

    if h.free_symbols - set(y):
        return scene
    return replace(scene, h=_field(h, y))

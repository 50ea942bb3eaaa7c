"""Where the emitted code is checked: the workspace and its delicate places.

- ``random``: uniform in the workspace box Y (``certificate.workspace``);
- ``boundary``: points projected onto h = 0 by Newton's method, then moved off it along
  the normal by 0 and +-1e-12 .. 1e-3 of the box diameter;
- ``switch``: the same for the filter's switch N = 0 (offsets without 0: the QP filter's
  Jacobian jumps there);
- ``saddle``: around the points where a = L_g h = 0 with b < 0 (saddles of a log-sum-exp
  composition, where kappa = kappa_d), at the point and at distances 1e-1 .. 1e-9 of the
  diameter;
- ``centre``: around the points where a = 0 and b >= 0 (the filter is undefined there:
  obstacle centres), at distances 1e-2 .. 1e-6 of the diameter. The points themselves
  are *excluded* from the region and listed.

The points with a = 0 are found by :func:`romsynth.filters.rom.issf_check` and by Gauss-Newton
on a(y) = 0 from spread starts. FOM states for the
functions of x put pi's coordinates at the ROM point (when pi reads states directly; for
another pi every state is drawn) and draw every other state uniformly within 1 of the
start state (or the start box's centre).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import sympy as sp

from romsynth.filters.rom import Region, RomFilter, issf_check
from romsynth.spec.problem import Problem

__all__ = ["PointSet", "sample_points"]

_BOUNDARY_OFFSETS = (0.0, 1e-12, -1e-12, 1e-9, -1e-9, 1e-6, -1e-6, 1e-3, -1e-3)
_SWITCH_OFFSETS = tuple(t for t in _BOUNDARY_OFFSETS if t != 0)
_SADDLE_DISTANCES = tuple(10.0**-k for k in range(1, 10))
_CENTRE_DISTANCES = tuple(10.0**-k for k in range(2, 7))
_DIRECTIONS = 6
_X_WIDTH = 1.0
_GRID_POINTS = 4096
_RANDOM_STARTS = 64
_NEWTON_STEPS = 30
_A_ZERO = 1e-12


@dataclass(frozen=True)
class PointSet:
    """ROM points, their FOM lifts and what was excluded.

    Attributes
    ----------
    y : (K, n) array
    x : (K, N) array
    kind : (K,) array of str
        ``random``, ``boundary``, ``switch``, ``saddle`` or ``centre``.
    excluded : tuple of tuples
        ROM points where the filter is undefined (a = 0, b >= 0), not in ``y``.
    saddles : tuple of tuples
        The points with a = 0 and b < 0 that were sampled around.
    """

    y: np.ndarray
    x: np.ndarray
    kind: np.ndarray
    excluded: tuple[tuple[float, ...], ...]
    saddles: tuple[tuple[float, ...], ...]

    @property
    def random_mask(self) -> np.ndarray:
        return self.kind == "random"


def _box(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    ws = problem.certificate.workspace
    return np.array([float(v) for v in ws.lower]), np.array([float(v) for v in ws.upper])


def _level_function(rom_filter: RomFilter, which: int) -> ca.Function:
    """``y -> (value, gradient)`` of h (which = 0) or N (which = 3) in the stable form."""
    y = ca.SX.sym("y", rom_filter.n)
    value = rom_filter.aux_function(y)[which]
    return ca.Function("level", [y], [value, ca.gradient(value, y)])


def _project(
    fun: ca.Function, starts: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Newton steps toward the zero set; returns converged points and unit normals."""
    Y = starts.copy()
    batch = fun.map(len(Y))
    for _ in range(40):
        v, g = (np.asarray(t) for t in batch(Y.T))
        v, g = v.ravel(), g.T
        g2 = np.einsum("ij,ij->i", g, g)
        step = np.where(g2 > 0, v / np.where(g2 > 0, g2, 1), 0)[:, None] * g
        Y = np.clip(Y - step, lo, hi)
    v, g = (np.asarray(t) for t in batch(Y.T))
    v, g = v.ravel(), g.T
    norm = np.linalg.norm(g, axis=1)
    ok = (np.abs(v) <= 1e-12 * max(1.0, float(np.median(np.abs(v)) or 1.0))) & (norm > 0)
    ok &= np.all((Y > lo) & (Y < hi), axis=1)
    return Y[ok], g[ok] / norm[ok, None]


def _offsets(base: np.ndarray, normals: np.ndarray, offsets, diam: float) -> np.ndarray:
    if not len(base):
        return np.zeros((0, base.shape[1]))
    return np.concatenate([base + t * diam * normals for t in offsets])


def _around(
    points, distances, rng: np.random.Generator, n: int, diam: float, centre: bool
) -> np.ndarray:
    if not points:
        return np.zeros((0, n))
    out = [] if centre else [np.asarray(points, float).reshape(-1, n)]
    for p in points:
        dirs = rng.normal(size=(_DIRECTIONS, n))
        dirs /= np.linalg.norm(dirs, axis=1)[:, None]
        for d in distances:
            out.append(np.asarray(p) + d * diam * dirs)
    return np.concatenate(out)


def _lift(problem: Problem, Y: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """FOM states with pi(x) = y where pi selects states; else states near the start only."""
    states = list(problem.fom.states)
    if problem.start.point is not None:
        centre = np.array([float(v) for v in problem.start.point])
    else:
        centre = np.array([(float(lo) + float(hi)) / 2 for lo, hi in problem.start.box])
    X = centre + rng.uniform(-_X_WIDTH, _X_WIDTH, size=(len(Y), len(states)))
    pi = list(problem.rom.state_projection)
    if all(isinstance(e, sp.Symbol) and e in states for e in pi) and len(set(pi)) == len(pi):
        for i, e in enumerate(pi):
            X[:, states.index(e)] = Y[:, i]
    return X


def _a_function(rom_filter: RomFilter) -> ca.Function:
    """``y -> (a, J_a, b)``: a = L_g h, its Jacobian and b (stable forms)."""
    y = ca.SX.sym("y", rom_filter.n)
    _, a, b, *_ = rom_filter.aux_function(y)
    return ca.Function("a", [y], [a, ca.jacobian(a, y), b])


def _grid_minima(fun: ca.Function, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Grid points where ||a|| is no larger than at any axis neighbour (Newton starts).

    A saddle of a composition has a narrow basin for Newton's method (the weights switch
    over a width ~ 1/sharpness), but it is a local minimum of ||a|| on a fine grid.
    """
    n = len(lo)
    per = max(3, int(_GRID_POINTS ** (1 / n)))
    axes = [np.linspace(a, b, per) for a, b in zip(lo, hi, strict=True)]
    pts = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    a = np.asarray(fun.map(len(pts))(pts.T)[0]).T
    norm = np.linalg.norm(a, axis=1).reshape((per,) * n)
    padded = np.pad(norm, 1, constant_values=np.inf)
    centre = tuple(slice(1, -1) for _ in range(n))
    is_min = np.ones(norm.shape, dtype=bool)
    for d in range(n):
        for shift in (-1, 1):
            sl = list(centre)
            sl[d] = slice(1 + shift, padded.shape[d] - 1 + shift)
            is_min &= norm <= padded[tuple(sl)]
    return pts[is_min.ravel()]


def _newton_zeros(fun: ca.Function, starts: np.ndarray, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Newton on a(y) = 0 from every start; the converged points and their b."""
    batch = fun.map(len(starts))
    Y = starts.copy()
    n = Y.shape[1]
    for _ in range(_NEWTON_STEPS):
        a, J, _b = (np.asarray(t) for t in batch(Y.T))
        a = a.T  # (K, m)
        J = J.T.reshape(len(Y), n, -1).transpose(0, 2, 1)  # (K, m, n)
        step = np.einsum("kij,kj->ki", np.linalg.pinv(J), a)
        Y = np.clip(Y - step, lo, hi)
    a, _J, b = (np.asarray(t) for t in batch(Y.T))
    norm = np.linalg.norm(a.T, axis=1)
    ok = np.all(np.isfinite(Y), axis=1) & (norm <= _A_ZERO * max(1.0, float(np.median(norm))))
    return Y[ok], np.asarray(b).ravel()[ok]


def _degenerate_points(
    rom_filter: RomFilter, lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator, seed: int
) -> tuple[list, list]:
    """Points with a = 0: (saddles with b < 0, centres with b >= 0).

    The union of :func:`romsynth.filters.rom.issf_check`'s search and Gauss-Newton on a = 0
    from uniformly spread starts (issf_check starts from the smallest ||a||, which the
    obstacle centres dominate, and can miss a saddle between them); the starts are the
    local minima of ||a|| on a grid over the box plus uniform points.
    """
    found = issf_check(
        rom_filter, Region(tuple(zip(lo, hi, strict=True))), samples=1024, starts=8, seed=seed
    )
    points = [(p.point, p.b) for p in (*found.degenerate_points, *found.infeasible_points)]
    fun = _a_function(rom_filter)
    starts = np.concatenate(
        [_grid_minima(fun, lo, hi), rng.uniform(lo, hi, (_RANDOM_STARTS, len(lo)))]
    )
    Y, b = _newton_zeros(fun, starts, lo, hi)
    points += [(tuple(float(v) for v in p), float(bb)) for p, bb in zip(Y, b, strict=True)]
    diam = float(np.linalg.norm(hi - lo))
    kept: list[tuple[tuple[float, ...], float]] = []
    for p, bb in points:
        if all(np.linalg.norm(np.subtract(p, q)) > 1e-7 * diam for q, _ in kept):
            kept.append((tuple(p), bb))
    return [p for p, bb in kept if bb < 0], [p for p, bb in kept if bb >= 0]


def sample_points(problem: Problem, rom_filter: RomFilter, samples: int, seed: int) -> PointSet:
    """The check's points (module docstring); ``samples`` uniform ones plus the special sets."""
    rng = np.random.default_rng(seed)
    lo, hi = _box(problem)
    n = len(lo)
    diam = float(np.linalg.norm(hi - lo))
    parts: list[tuple[str, np.ndarray]] = [("random", rng.uniform(lo, hi, size=(samples, n)))]
    base = max(8, samples // 100)
    for which, offsets, label in (
        (0, _BOUNDARY_OFFSETS, "boundary"),
        (3, _SWITCH_OFFSETS, "switch"),
    ):
        pts, normals = _project(
            _level_function(rom_filter, which), rng.uniform(lo, hi, (base, n)), lo, hi
        )
        parts.append((label, _offsets(pts, normals, offsets, diam)))
    saddles, centres = _degenerate_points(rom_filter, lo, hi, rng, seed)
    parts.append(("saddle", _around(saddles, _SADDLE_DISTANCES, rng, n, diam, False)))
    parts.append(("centre", _around(centres, _CENTRE_DISTANCES, rng, n, diam, True)))
    Y = np.concatenate([p for _, p in parts])
    kind = np.concatenate([np.full(len(p), label) for label, p in parts])
    inside = np.all((Y >= lo) & (Y <= hi), axis=1)
    Y, kind = Y[inside], kind[inside]
    X = _lift(problem, Y, rng)
    excluded = tuple(tuple(float(v) for v in p) for p in centres)
    return PointSet(Y, X, kind, excluded, tuple(tuple(float(v) for v in p) for p in saddles))

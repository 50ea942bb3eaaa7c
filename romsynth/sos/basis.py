"""Monomial bases for Gram matrices: half the Newton polytope, then diagonal pruning.

If p = sum_k q_k^2, every monomial z^beta of every q_k satisfies 2 beta in N(p), the
Newton polytope conv(supp p) (Reznick, "Extremal PSD forms with few terms", Duke Math. J.
45, 1978, Thm. 1): so the Gram basis m(z) can be restricted to the integer points of
(1/2) N(p). Then diagonal consistency: if 2 beta is not in supp p and is not m_i + m_j for
two *other* basis elements, the coefficient of z^(2 beta) in m'Qm is Q_beta,beta alone, so
it is 0, so (Q PSD) the whole row is 0 and beta can be dropped; repeat until nothing
changes (Löfberg, "Pre- and post-processing sum-of-squares programs in practice", IEEE TAC
54, 2009).

For decision polynomials the *structural* support (every monomial whose coefficient is not
identically zero) is used; it contains the support of every instance, so the reduction
stays valid. A basis that is too small only makes a program infeasible or a check fail: the
exact checks never trust the basis, they verify p = m'Gm coefficient by coefficient.

Membership in (1/2) N(p) uses scipy: the points are projected onto their affine hull
(lower-dimensional polytopes, e.g. forms, whose support lies in a hyperplane sum(alpha) = d),
then tested against the facets of a Qhull convex hull in that hull's coordinates, or by one
feasibility LP per candidate (2 beta = sum_k t_k alpha_k, t >= 0, sum t = 1) when the hull
is high-dimensional or Qhull fails.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence

import numpy as np

from romsynth.sos.polynomials import Monomial, add_monomials, monomial_degree

__all__ = [
    "monomials",
    "sort_monomials",
    "in_newton_polytope",
    "half_newton_candidates",
    "prune_diagonal",
    "newton_basis",
    "gram_products",
]

_TOL = 1e-9
_HULL_MAX_DIM = 4


def sort_monomials(ms: Iterable[Monomial]) -> tuple[Monomial, ...]:
    """Graded order: by degree, then lexicographically with z_1 first (x^2, xy, y^2)."""
    return tuple(sorted(set(ms), key=lambda m: (monomial_degree(m), tuple(-e for e in m))))


def monomials(
    nvars: int,
    min_degree: int,
    max_degree: int,
    upper: Sequence[int] | None = None,
    lower: Sequence[int] | None = None,
) -> tuple[Monomial, ...]:
    """All z^alpha in ``nvars`` variables with min_degree <= |alpha| <= max_degree (and
    lower_k <= alpha_k <= upper_k when given), in graded order."""
    if max_degree < max(min_degree, 0):
        return ()
    upper = list(upper) if upper is not None else [max_degree] * nvars
    lower = list(lower) if lower is not None else [0] * nvars
    out = []
    ranges = [range(lo, min(hi, max_degree) + 1) for lo, hi in zip(lower, upper, strict=True)]
    for alpha in itertools.product(*ranges):
        if min_degree <= sum(alpha) <= max_degree:
            out.append(tuple(alpha))
    return sort_monomials(out)


def _affine_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Origin and orthonormal directions (rows) of the affine hull of ``points``."""
    origin = points[0]
    diffs = points - origin
    if not np.any(diffs):
        return origin, np.zeros((0, points.shape[1]))
    _, s, vt = np.linalg.svd(diffs, full_matrices=False)
    rank = int(np.sum(s > _TOL * max(1.0, s[0])))
    return origin, vt[:rank]


def in_newton_polytope(
    support: Iterable[Monomial], candidates: Sequence[Monomial], method: str = "auto"
) -> list[bool]:
    """For each candidate c: is c in conv(support)? (``method``: auto, hull or lp)."""
    pts = np.array(sorted(set(support)), dtype=float)
    if not len(candidates):
        return []
    cand = np.array(candidates, dtype=float)
    origin, frame = _affine_frame(pts)
    # In the affine hull?
    rel = cand - origin
    inside_hull = np.linalg.norm(rel - (rel @ frame.T) @ frame, axis=1) <= 1e-7
    dim = frame.shape[0]
    if dim == 0:
        return [bool(x) for x in inside_hull]
    y_pts = (pts - origin) @ frame.T
    y_cand = rel @ frame.T
    if dim == 1:
        lo, hi = y_pts[:, 0].min(), y_pts[:, 0].max()
        ok = (y_cand[:, 0] >= lo - 1e-7) & (y_cand[:, 0] <= hi + 1e-7)
        return [bool(a and b) for a, b in zip(inside_hull, ok, strict=True)]
    if method == "hull" or (method == "auto" and dim <= _HULL_MAX_DIM):
        from scipy.spatial import QhullError

        try:
            return _hull_test(y_pts, y_cand, inside_hull)
        except QhullError:  # degenerate input for Qhull: use the LP
            if method == "hull":
                raise
    return [bool(h) and _lp_inside(pts, c) for h, c in zip(inside_hull, cand, strict=True)]


def _hull_test(y_pts: np.ndarray, y_cand: np.ndarray, inside_hull: np.ndarray) -> list[bool]:
    from scipy.spatial import ConvexHull

    hull = ConvexHull(y_pts)
    slack = y_cand @ hull.equations[:, :-1].T + hull.equations[:, -1]
    ok = np.all(slack <= 1e-7, axis=1)
    return [bool(a and b) for a, b in zip(inside_hull, ok, strict=True)]


def _lp_inside(pts: np.ndarray, c: np.ndarray) -> bool:
    from scipy.optimize import linprog

    k = pts.shape[0]
    a_eq = np.vstack([pts.T, np.ones((1, k))])
    b_eq = np.concatenate([c, [1.0]])
    res = linprog(np.zeros(k), A_eq=a_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    return res.status == 0


def half_newton_candidates(
    support: Iterable[Monomial], method: str = "auto"
) -> tuple[Monomial, ...]:
    """The integer points beta with 2 beta in N(p) = conv(support)."""
    support = sorted(set(support))
    if not support:
        return ()
    n = len(support[0])
    degs = [monomial_degree(m) for m in support]
    upper = [max(m[k] for m in support) // 2 for k in range(n)]
    lower = [-(-min(m[k] for m in support) // 2) for k in range(n)]
    box = monomials(n, -(-min(degs) // 2), max(degs) // 2, upper, lower)
    doubled = [tuple(2 * e for e in m) for m in box]
    keep = in_newton_polytope(support, doubled, method)
    return tuple(m for m, k in zip(box, keep, strict=True) if k)


def gram_products(basis: Sequence[Monomial]) -> dict[Monomial, list[tuple[int, int]]]:
    """For each monomial alpha, the ordered index pairs (i, j) with m_i + m_j = alpha."""
    out: dict[Monomial, list[tuple[int, int]]] = {}
    for i, a in enumerate(basis):
        for j, b in enumerate(basis):
            out.setdefault(add_monomials(a, b), []).append((i, j))
    return out


def prune_diagonal(basis: Sequence[Monomial], support: Iterable[Monomial]) -> tuple[Monomial, ...]:
    """Drop beta while 2 beta is neither in ``support`` nor m_i + m_j for i != j (module
    docstring)."""
    support = set(support)
    current = list(basis)
    while True:
        cross: set[Monomial] = set()
        for i, a in enumerate(current):
            for b in current[i + 1 :]:
                cross.add(add_monomials(a, b))
        kept = [
            m for m in current if add_monomials(m, m) in support or add_monomials(m, m) in cross
        ]
        if len(kept) == len(current):
            return tuple(current)
        current = kept


def newton_basis(support: Iterable[Monomial], method: str = "auto") -> tuple[Monomial, ...]:
    """Half the Newton polytope of ``support``, diagonally pruned, in graded order."""
    support = set(support)
    return sort_monomials(prune_diagonal(half_newton_candidates(support, method), support))

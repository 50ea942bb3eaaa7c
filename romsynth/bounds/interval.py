"""Sound bounds over boxes: ball arithmetic (python-flint ``arb``) with subdivision.

Every public function returns two numbers: a rigorous bound and a sampled value actually
attained at a reported witness point (seeded random samples, box corners and centre, then
local optimisation). Their ratio or gap is the bound's tightness (docs/method.md, section 4).

The rigorous bound comes from a best-first branch and bound: the queue is ordered by each
sub-box's rigorous upper bound, the top sub-box is bisected (along the coordinate with the
largest affine sensitivity ``|coefficient|``, else the widest side), and the search stops when
the gap to the sampled value meets ``rel_tol`` (or ``abs_tol``) or a budget is spent. On each
sub-box the expression (compiled once from the sympy tree) is enclosed in affine arithmetic
intersected with ball arithmetic (see :mod:`romsynth.bounds.affine`); every rounding is
absorbed by arb and the final bound is rounded outward to a float.

A rigorous bound is never invented: when some sub-box keeps a non-finite enclosure (a pole,
``log``/``sqrt`` of a nonpositive value, a division by a ball containing zero) down to the
minimum width, or when the budget runs out while such a box remains, the status is
``"could_not_bound"`` and the rigorous field is ``None``, with the location in ``reason``.

The optional ``region=(g, c)`` restricts every bound to ``{x in box : g(x) >= -c}``, e.g. the
relevant region ``Y_c = {y in Y : h(y) >= -c}`` (docs/method.md, section 2). Sub-boxes on
which ``g < -c`` is proved are discarded; sub-boxes straddling the boundary are kept whole.
``regions=[(g1, c1), (g2, c2), ...]`` intersects several such constraints (``region=`` and
``regions=`` may be combined): a sub-box is discarded as soon as one constraint is proved
to fail on all of it, and counts as inside once every one is proved to hold.

Ellipsoids (``ellipsoid=``)
---------------------------
``ellipsoid=(symbols, P, beta)`` (or an :class:`romsynth.bounds.ellipsoid.Ellipsoid`) adds
coordinates ``z = symbols`` ranging over ``Omega = {z : z' P z <= beta}`` itself, not over the
box around it (docs/method.md, section 4: ``sup`` over ``Y_c`` and ``Omega_beta``). The
search runs in coordinates ``u`` with ``z = M u``, ``M`` an exact rational matrix close to
``sqrt(beta) L^-T`` (``P = L L'``) for which ``M' P M - beta I > 0`` is proved in exact rational
arithmetic, so the unit ball's image contains ``Omega`` (:mod:`romsynth.bounds.ellipsoid`);
sub-boxes that miss the unit ball are discarded and the others are cut down to it. The
ellipsoid's symbols may be box symbols too (then their box sides also constrain them) or
not (then the domain is the box times ``Omega``). The witness lists the box symbols, then
the ellipsoid symbols that are not box symbols, in the caller's coordinates.

Equivalent forms (``alternatives=``)
------------------------------------
One symbolic form of a function is often well conditioned on part of the domain only: the
half-Sontag correction ``tau s a / (2 (R - N))`` cancels catastrophically where ``N >> 0``,
its identical form ``(N + R) a / (2 s)`` is ``0/0`` where ``s -> 0``. Every public function
accepts ``alternatives``: a sequence of extra expressions, each of the same shape as the
main one. On every sub-box each form is enclosed and the enclosure used is the
*intersection of the finite ones*; a sub-box is non-finite only if every form's enclosure
is. The branch and bound is otherwise unchanged. The sampled value at a point is the
smallest float value of the quantity among the forms finite there (the main form's alone
when it is the only one): a float evaluation of an ill-conditioned form can overshoot the
true value by more than the rigorous bound, tightened by the good forms, leaves room for.

Why this is rigorous, *given the promise below*: a finite enclosure of a form over a box
proves that form is defined on the whole box and contains its range there. If all forms
equal one function ``F`` wherever they are defined, every finite enclosure contains the
range of ``F`` over the box, hence so does their intersection. A non-finite enclosure
carries no information (it is the "cannot enclose" ball), so skipping it loses nothing;
``F`` is what is bounded, also at points where some forms are undefined but one is not.

THE PROMISE IS THE CALLER'S, AND IT IS NOT CHECKED: every alternative must equal the main
expression (entry by entry) at every point where both are defined, e.g. because they are
related by a proved algebraic identity such as ``(R - N)(R + N) = tau s^2``. An alternative
that is *not* identical makes the result a bound of no particular function: the intersection
may drop values of the main form, and the reported "rigorous" bound can be false. The only
detection is incidental: if two finite enclosures on a box are disjoint (which proves the
forms differ) :class:`InconsistentAlternativesError` is raised; overlapping enclosures prove
nothing. Test identities independently (symbolically, or at high precision) before use.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Literal

import sympy

from romsynth.bounds._domain import Domain
from romsynth.bounds._objectives import NormObjective, ScalarObjective, SpectralObjective
from romsynth.bounds._search import Objective, SearchResult, Settings, maximise
from romsynth.bounds.box import Box
from romsynth.bounds.ellipsoid import Ellipsoid
from romsynth.bounds.enclosure import InconsistentAlternativesError

__all__ = [
    "Bound",
    "Extremum",
    "InconsistentAlternativesError",
    "SearchOptions",
    "inf",
    "sup",
    "sup_abs",
    "sup_norm",
    "sup_spectral_norm",
]

Status = Literal["bounded", "could_not_bound"]
Label = Literal["interval", "sampled"]
RegionSpec = tuple[sympy.Expr, float | sympy.Expr] | None
EllipsoidSpec = Ellipsoid | tuple[Sequence[sympy.Symbol], object, object] | None

DEFAULT_MAX_BOXES = 20000
DEFAULT_TIME_LIMIT = 10.0
DEFAULT_REL_TOL = 1e-3
DEFAULT_SEED = 0


@dataclass(frozen=True)
class SearchOptions:
    """Secondary knobs of the search (the main budgets are keyword arguments).

    Attributes
    ----------
    abs_tol : float
        Absolute gap that also counts as converged (for suprema near zero).
    min_width : float
        Sub-boxes whose widest side is at most this are not split further.
    n_samples : int
        Uniform random sample points (besides the centre and the corners).
    n_starts : int
        Local optimisations started from the best samples.
    affine : bool
        Use affine arithmetic (intersected with ball arithmetic) rather than plain balls.
    prune_forms : bool
        With ``alternatives``: on the sub-boxes of a box, skip the forms that were finite
        there but not competitive (no end of any output within one merged width of the
        tightest), evaluating every form again every few levels. Any subset of identical
        forms gives a rigorous enclosure, so this only trades a little tightness per box
        (about 1-2 % on certify's filter Jacobians) for time (about 20 %).
    """

    abs_tol: float = 1e-9
    min_width: float = 1e-9
    n_samples: int = 2000
    n_starts: int = 4
    affine: bool = True
    prune_forms: bool = False


@dataclass(frozen=True)
class Bound:
    """Upper bound of the supremum of a nonnegative quantity (``|f|``, ``||f||``, ``||J||``).

    Attributes
    ----------
    quantity : str
        Name given by the caller.
    upper : float | None
        Rigorous upper bound of the supremum, rounded up to a float; None when not bounded.
    lower : float | None
        Best sampled value: the quantity evaluated (floats) at ``witness``, so
        ``lower <= sup``. None when no sample point was valid (see ``reason``).
    witness : tuple[float, ...]
        The point achieving ``lower``, in box symbol order (empty when ``lower`` is None).
    ratio : float | None
        ``upper / lower`` when both exist and ``lower > 0``: the bound's tightness.
    gap : float | None
        ``upper - lower`` when both exist.
    converged : bool
        True when the gap target (``rel_tol``, ``abs_tol``) was met (or the region was
        proved empty); False when a budget ran out first (the bound is still rigorous, just
        not as tight as asked) or no bound was found.
    status : str
        ``"bounded"`` or ``"could_not_bound"``.
    reason : str
        Plain-words account of how the search ended.
    boxes : int
        Sub-boxes evaluated.
    elapsed : float
        Seconds spent.
    label : str
        ``"interval"`` when ``upper`` is a rigorous bound, ``"sampled"`` when only the
        sampled lower value exists.
    region_empty : bool
        True when the region was proved empty (then ``upper`` is 0.0, vacuously).
    samples : int
        Number of valid sample points evaluated.
    """

    quantity: str
    upper: float | None
    lower: float | None
    witness: tuple[float, ...]
    ratio: float | None
    gap: float | None
    converged: bool
    status: Status
    reason: str
    boxes: int
    elapsed: float
    label: Label
    region_empty: bool
    samples: int


@dataclass(frozen=True)
class Extremum:
    """Rigorous and sampled values of a supremum or an infimum of a scalar.

    For ``sense == "sup"``: ``rigorous >= sup f >= sampled``.
    For ``sense == "inf"``: ``rigorous <= inf f <= sampled`` (a margin check needs
    ``rigorous``, a rigorous lower bound of the minimum).

    Attributes
    ----------
    quantity : str
        Name given by the caller.
    sense : str
        ``"sup"`` or ``"inf"``.
    rigorous : float | None
        Rigorous bound (rounded outward); None when not bounded. When the region was proved
        empty it is ``-inf`` for a supremum and ``+inf`` for an infimum (vacuous).
    sampled : float | None
        The function evaluated (floats) at ``witness``; None when no sample was valid.
    witness : tuple[float, ...]
        The point achieving ``sampled``.
    gap : float | None
        ``|rigorous - sampled|`` when both are finite.
    converged, status, reason, boxes, elapsed, label, region_empty, samples
        As in :class:`Bound`.
    """

    quantity: str
    sense: Literal["sup", "inf"]
    rigorous: float | None
    sampled: float | None
    witness: tuple[float, ...]
    gap: float | None
    converged: bool
    status: Status
    reason: str
    boxes: int
    elapsed: float
    label: Label
    region_empty: bool
    samples: int


# -- inputs ---------------------------------------------------------------------------------


def _as_expr(value: object) -> sympy.Expr:
    """Accept sympy objects and Python numbers; refuse strings (nothing is parsed)."""
    if isinstance(value, sympy.Basic):
        return value
    if isinstance(value, bool) or not isinstance(value, int | float | Fraction):
        raise TypeError(f"expected a sympy expression or a number, got {type(value).__name__}")
    if isinstance(value, Fraction):
        return sympy.Rational(value.numerator, value.denominator)
    return sympy.Integer(value) if isinstance(value, int) else sympy.Float(value)


def _free_symbols(expr: sympy.Basic) -> set[sympy.Symbol]:
    """``expr.free_symbols``, walking shared sub-expressions once (sympy walks the tree, which
    for a filter's Jacobian is millions of nodes where the graph has a few hundred)."""
    seen: set[sympy.Basic] = set()
    found: set[sympy.Symbol] = set()
    stack = [expr]
    while stack:
        node = stack.pop()
        if node in seen:
            continue
        seen.add(node)
        if isinstance(node, sympy.Symbol):
            found.add(node)
        elif node.args:
            if isinstance(node, sympy.Derivative | sympy.Integral | sympy.Subs | sympy.Lambda):
                found |= node.free_symbols  # bound variables: let sympy decide
            else:
                stack.extend(node.args)
    return found


def _check_symbols(exprs: Sequence[sympy.Expr], box: Box | Domain) -> None:
    known = set(box.allowed) if isinstance(box, Domain) else set(box.symbols)
    where = "the box or the ellipsoid" if isinstance(box, Domain) else "the box"
    for e in exprs:
        extra = _free_symbols(e) - known
        if extra:
            names = ", ".join(sorted(f"{s} ({s.assumptions0})" for s in extra))
            raise ValueError(f"free symbols not in {where}: {names}")


def _as_vector(exprs: object) -> list[sympy.Expr]:
    if isinstance(exprs, sympy.MatrixBase):
        if 1 not in exprs.shape:
            raise ValueError(f"sup_norm expects a column or row vector, got shape {exprs.shape}")
    elif isinstance(exprs, str) or not isinstance(exprs, Sequence):
        raise TypeError("sup_norm expects a sympy Matrix or a sequence of expressions")
    components = [_as_expr(e) for e in exprs]
    if not components:
        raise ValueError("sup_norm expects at least one component")
    return components


def _as_matrix(matrix: object) -> sympy.ImmutableMatrix:
    if isinstance(matrix, sympy.MatrixBase):
        return sympy.ImmutableMatrix(
            matrix.shape[0], matrix.shape[1], [_as_expr(e) for e in matrix]
        )
    if isinstance(matrix, str) or not isinstance(matrix, Sequence):
        raise TypeError("sup_spectral_norm expects a sympy Matrix or a sequence of rows")
    rows = [[_as_expr(e) for e in row] for row in matrix]
    if not rows or len({len(r) for r in rows}) != 1:
        raise ValueError("matrix rows must be non-empty and of equal length")
    return sympy.ImmutableMatrix(len(rows), len(rows[0]), [e for r in rows for e in r])


def _scalar_alternatives(
    alternatives: Sequence[object], box: Box | Domain
) -> tuple[sympy.Expr, ...]:
    if isinstance(alternatives, str | sympy.Basic) or not isinstance(alternatives, Sequence):
        raise TypeError("alternatives must be a sequence of expressions")
    forms = tuple(_as_expr(e) for e in alternatives)
    _check_symbols(forms, box)
    return forms


def _vector_alternatives(
    alternatives: Sequence[object], length: int, box: Box | Domain
) -> tuple[tuple[sympy.Expr, ...], ...]:
    if isinstance(alternatives, str | sympy.Basic) or not isinstance(alternatives, Sequence):
        raise TypeError("alternatives must be a sequence of vectors")
    forms = tuple(tuple(_as_vector(form)) for form in alternatives)
    for form in forms:
        if len(form) != length:
            raise ValueError(
                f"every alternative must have {length} components like the main vector, "
                f"got {len(form)}"
            )
        _check_symbols(form, box)
    return forms


def _matrix_alternatives(
    alternatives: Sequence[object], shape: tuple[int, int], box: Box | Domain
) -> tuple[sympy.ImmutableMatrix, ...]:
    if isinstance(alternatives, str | sympy.Basic) or not isinstance(alternatives, Sequence):
        raise TypeError("alternatives must be a sequence of matrices")
    forms = tuple(_as_matrix(form) for form in alternatives)
    for form in forms:
        if form.shape != shape:
            raise ValueError(
                f"every alternative must have the shape {shape} of the main matrix, "
                f"got {form.shape}"
            )
        _check_symbols(list(form), box)
    return forms


def _settings(
    max_boxes: int, time_limit: float, rel_tol: float, seed: int, options: SearchOptions | None
) -> Settings:
    opts = options or SearchOptions()
    if max_boxes < 1 or time_limit <= 0 or rel_tol < 0:
        raise ValueError("max_boxes must be >= 1, time_limit > 0 and rel_tol >= 0")
    return Settings(
        max_boxes=max_boxes,
        time_limit=time_limit,
        rel_tol=rel_tol,
        abs_tol=opts.abs_tol,
        min_width=opts.min_width,
        n_samples=opts.n_samples,
        n_starts=opts.n_starts,
        seed=seed,
        affine=opts.affine,
        prune_forms=opts.prune_forms,
    )


def _default_name(prefix: str, expr: object) -> str:
    text = str(expr)
    return f"{prefix}({text if len(text) <= 60 else text[:57] + '...'})"


# -- outputs --------------------------------------------------------------------------------


def _bound(quantity: str, res: SearchResult) -> Bound:
    bounded = math.isfinite(res.upper) or res.region_empty
    upper = (0.0 if res.region_empty else res.upper) if bounded else None
    lower = res.lower
    both = upper is not None and lower is not None
    return Bound(
        quantity=quantity,
        upper=upper,
        lower=lower,
        witness=res.witness,
        ratio=upper / lower if both and lower > 0 else None,
        gap=upper - lower if both else None,
        converged=res.converged,
        status="bounded" if bounded else "could_not_bound",
        reason=res.reason,
        boxes=res.boxes,
        elapsed=res.elapsed,
        label="interval" if bounded else "sampled",
        region_empty=res.region_empty,
        samples=res.samples,
    )


def _extremum(quantity: str, sense: Literal["sup", "inf"], res: SearchResult) -> Extremum:
    sign = 1.0 if sense == "sup" else -1.0
    bounded = math.isfinite(res.upper) or res.region_empty
    rigorous = sign * res.upper if bounded else None
    sampled = None if res.lower is None else sign * res.lower
    finite = rigorous is not None and sampled is not None and math.isfinite(rigorous)
    return Extremum(
        quantity=quantity,
        sense=sense,
        rigorous=rigorous,
        sampled=sampled,
        witness=res.witness,
        gap=abs(rigorous - sampled) if finite else None,
        converged=res.converged,
        status="bounded" if bounded else "could_not_bound",
        reason=res.reason,
        boxes=res.boxes,
        elapsed=res.elapsed,
        label="interval" if bounded else "sampled",
        region_empty=res.region_empty,
        samples=res.samples,
    )


def _domain(
    box: Box,
    region: RegionSpec,
    regions: Sequence[RegionSpec],
    ellipsoid: Ellipsoid | tuple | None,
) -> Domain:
    dom = Domain.build(box, region, regions, ellipsoid)
    _check_symbols([_as_expr(g) for g, _ in dom.specs], dom)
    return dom


def _run(objective: Objective, dom: Domain, settings: Settings) -> SearchResult:
    start = time.perf_counter()
    res = maximise(objective, dom.box, dom.regions(settings.affine), settings)
    res = dataclasses.replace(
        res, elapsed=time.perf_counter() - start, witness=dom.witness(res.witness)
    )
    if res.region_empty:  # a float sample "inside" a proved-empty region is rounding noise
        res = dataclasses.replace(res, lower=None, witness=(), converged=True)
    return res


# -- public API -----------------------------------------------------------------------------


def sup_abs(
    expr: sympy.Expr,
    box: Box,
    *,
    quantity: str | None = None,
    region: RegionSpec = None,
    regions: Sequence[RegionSpec] = (),
    ellipsoid: EllipsoidSpec = None,
    max_boxes: int = DEFAULT_MAX_BOXES,
    time_limit: float = DEFAULT_TIME_LIMIT,
    rel_tol: float = DEFAULT_REL_TOL,
    seed: int = DEFAULT_SEED,
    options: SearchOptions | None = None,
    alternatives: Sequence[sympy.Expr] = (),
) -> Bound:
    """Rigorous upper bound of ``sup |expr|`` over ``box`` (optionally within a region).

    Parameters
    ----------
    expr : sympy.Expr
        Scalar expression in the box symbols.
    box : Box
        Domain.
    quantity : str, optional
        Name recorded in the result.
    region : (sympy.Expr, float), optional
        ``(g, c)``: only points with ``g(x) >= -c`` count.
    regions : sequence of (sympy.Expr, float), optional
        More such constraints; the domain is the box intersected with all of them.
    ellipsoid : (symbols, P, beta) or Ellipsoid, optional
        Coordinates ranging over ``{z : z' P z <= beta}`` (module docstring, "Ellipsoids").
    max_boxes, time_limit, rel_tol : int, float, float
        Budgets and the target relative gap between the rigorous and the sampled value.
    seed : int
        Seed of the sampling (results are reproducible).
    options : SearchOptions, optional
        Secondary knobs.
    alternatives : sequence of sympy.Expr, optional
        Extra forms of ``expr`` that the CALLER PROMISES are identical to it wherever both
        are defined (module docstring, "Equivalent forms"); each sub-box uses the
        intersection of the finite enclosures. A non-identical alternative can make the
        bound false.

    Returns
    -------
    Bound
    """
    expr = _as_expr(expr)
    dom = _domain(box, region, regions, ellipsoid)
    _check_symbols([expr], dom)
    forms = _scalar_alternatives(alternatives, dom)
    settings = _settings(max_boxes, time_limit, rel_tol, seed, options)
    objective = ScalarObjective(
        dom.substitute(expr),
        dom.box.symbols,
        "abs",
        settings.affine,
        tuple(dom.substitute(f) for f in forms),
    )
    return _bound(quantity or _default_name("sup_abs", expr), _run(objective, dom, settings))


def sup_norm(
    vector_exprs: sympy.MatrixBase | Sequence[sympy.Expr],
    box: Box,
    *,
    quantity: str | None = None,
    region: RegionSpec = None,
    regions: Sequence[RegionSpec] = (),
    ellipsoid: EllipsoidSpec = None,
    max_boxes: int = DEFAULT_MAX_BOXES,
    time_limit: float = DEFAULT_TIME_LIMIT,
    rel_tol: float = DEFAULT_REL_TOL,
    seed: int = DEFAULT_SEED,
    options: SearchOptions | None = None,
    alternatives: Sequence[sympy.MatrixBase | Sequence[sympy.Expr]] = (),
) -> Bound:
    """Rigorous upper bound of ``sup ||f(x)||_2`` (Euclidean norm) over ``box``.

    Per sub-box the bound is the smaller of ``sqrt(sum_i max|F_i|**2)`` over the component
    enclosures and ``sqrt`` of the affine enclosure of ``sum_i f_i**2``, rounded outward in
    arb. Parameters are as in :func:`sup_abs`; ``vector_exprs`` is a sympy column/row Matrix or a
    sequence of expressions, and ``alternatives`` a sequence of vectors of the same length,
    promised identical to it component by component (module docstring, "Equivalent forms":
    a non-identical alternative can make the bound false).

    Returns
    -------
    Bound
    """
    exprs = _as_vector(vector_exprs)
    dom = _domain(box, region, regions, ellipsoid)
    _check_symbols(exprs, dom)
    forms = _vector_alternatives(alternatives, len(exprs), dom)
    settings = _settings(max_boxes, time_limit, rel_tol, seed, options)
    objective = NormObjective(
        [dom.substitute(e) for e in exprs],
        dom.box.symbols,
        settings.affine,
        tuple(tuple(dom.substitute(e) for e in form) for form in forms),
    )
    return _bound(quantity or _default_name("sup_norm", exprs), _run(objective, dom, settings))


def sup_spectral_norm(
    matrix_exprs: sympy.MatrixBase | Sequence[Sequence[sympy.Expr]],
    box: Box,
    *,
    quantity: str | None = None,
    region: RegionSpec = None,
    regions: Sequence[RegionSpec] = (),
    ellipsoid: EllipsoidSpec = None,
    max_boxes: int = DEFAULT_MAX_BOXES,
    time_limit: float = DEFAULT_TIME_LIMIT,
    rel_tol: float = DEFAULT_REL_TOL,
    seed: int = DEFAULT_SEED,
    options: SearchOptions | None = None,
    alternatives: Sequence[sympy.MatrixBase | Sequence[Sequence[sympy.Expr]]] = (),
) -> Bound:
    """Rigorous upper bound of ``sup ||J(x)||_2`` (largest singular value) over ``box``.

    Per sub-box the bound is the smaller of the entrywise-magnitude bound
    ``||J||_2 <= || (max|J_ij|) ||_2`` (Collatz-Wielandt inequality evaluated in arb) and a
    second-order bound on ``lambda_max(J^T J)`` from its affine enclosure, proved by a
    Cholesky factorisation in ball arithmetic (see ``SpectralObjective``). Parameters are as
    in :func:`sup_abs`; ``alternatives`` is a sequence of matrices of the same shape,
    promised identical to it entry by entry (module docstring, "Equivalent forms": a
    non-identical alternative can make the bound false). For a Jacobian, differentiate
    identical forms of the function: identical functions on an open set have identical
    derivatives there.

    Returns
    -------
    Bound
    """
    matrix = _as_matrix(matrix_exprs)
    dom = _domain(box, region, regions, ellipsoid)
    _check_symbols(list(matrix), dom)
    forms = _matrix_alternatives(alternatives, matrix.shape, dom)
    settings = _settings(max_boxes, time_limit, rel_tol, seed, options)
    objective = SpectralObjective(
        dom.substitute(matrix),
        dom.box.symbols,
        settings.affine,
        tuple(dom.substitute(form) for form in forms),
    )
    return _bound(
        quantity or _default_name("sup_spectral_norm", matrix.tolist()),
        _run(objective, dom, settings),
    )


def _extreme(
    expr: object,
    dom: Domain,
    sense: Literal["sup", "inf"],
    quantity: str | None,
    settings: Settings,
    alternatives: Sequence[object],
) -> Extremum:
    expr = _as_expr(expr)
    _check_symbols([expr], dom)
    forms = _scalar_alternatives(alternatives, dom)
    objective = ScalarObjective(
        dom.substitute(expr),
        dom.box.symbols,
        "max" if sense == "sup" else "min",
        settings.affine,
        tuple(dom.substitute(f) for f in forms),
    )
    return _extremum(quantity or _default_name(sense, expr), sense, _run(objective, dom, settings))


def sup(
    expr: sympy.Expr,
    box: Box,
    *,
    quantity: str | None = None,
    region: RegionSpec = None,
    regions: Sequence[RegionSpec] = (),
    ellipsoid: EllipsoidSpec = None,
    max_boxes: int = DEFAULT_MAX_BOXES,
    time_limit: float = DEFAULT_TIME_LIMIT,
    rel_tol: float = DEFAULT_REL_TOL,
    seed: int = DEFAULT_SEED,
    options: SearchOptions | None = None,
    alternatives: Sequence[sympy.Expr] = (),
) -> Extremum:
    """Supremum of a scalar: ``rigorous >= sup expr >= sampled``.

    Parameters are as in :func:`sup_abs` (including the caller's promise on
    ``alternatives``).

    Returns
    -------
    Extremum
        With ``sense == "sup"``.
    """
    settings = _settings(max_boxes, time_limit, rel_tol, seed, options)
    dom = _domain(box, region, regions, ellipsoid)
    return _extreme(expr, dom, "sup", quantity, settings, alternatives)


def inf(
    expr: sympy.Expr,
    box: Box,
    *,
    quantity: str | None = None,
    region: RegionSpec = None,
    regions: Sequence[RegionSpec] = (),
    ellipsoid: EllipsoidSpec = None,
    max_boxes: int = DEFAULT_MAX_BOXES,
    time_limit: float = DEFAULT_TIME_LIMIT,
    rel_tol: float = DEFAULT_REL_TOL,
    seed: int = DEFAULT_SEED,
    options: SearchOptions | None = None,
    alternatives: Sequence[sympy.Expr] = (),
) -> Extremum:
    """Infimum of a scalar: ``rigorous <= inf expr <= sampled`` (what a margin check needs).

    Parameters are as in :func:`sup_abs` (including the caller's promise on
    ``alternatives``).

    When only the sign matters (e.g. the ISSf separation ``inf max(||a||^2, -b) > 0``
    over ``Y_c``), pass a loose ``rel_tol`` such as 0.5: the gap target is met once
    ``rigorous >= (1 - rel_tol) * sampled``, so for a clearly positive minimum the search
    stops as soon as positivity is proved (0.5: half the sampled minimum; up to 0.9 still
    proves it, a little sooner); the default ``1e-3`` keeps splitting to pin the value
    down, which positivity does not need. Decide on ``rigorous > 0``, not on
    ``converged``. Measured on the three-disc hopper region (log-sum-exp, k = 20) with the
    filter's ``s_forms``/``b_forms`` as alternatives: about 4000 sub-boxes, a few seconds.

    Returns
    -------
    Extremum
        With ``sense == "inf"``.
    """
    settings = _settings(max_boxes, time_limit, rel_tol, seed, options)
    dom = _domain(box, region, regions, ellipsoid)
    return _extreme(expr, dom, "inf", quantity, settings, alternatives)

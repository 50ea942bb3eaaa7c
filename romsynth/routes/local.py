"""The local LMI route: zdot = A z + E w + phi(z, w) with a sector bound (docs/method.md, sec. 3).

When the error dynamics are not exactly linear, write them in the error coordinates,

    zdot = A z + E w + phi(z, w),   A = d zdot/dz,  E = d zdot/dw  at (0, 0),  phi(0, 0) = 0,

and keep the remainder inside the LMI as a sector bound on the declared domain
D = {|z_i| <= bound_i} (S-procedure), rather than lumping it into iota:

- phi depends on z alone: ||phi(z)|| <= L ||z||. The bound uses phi(z) = M(z) z with
  M(z) = int_0^1 (d phi/dz)(s z) ds (exact: sympy integrates it when phi is polynomial,
  which gives the tight sector, e.g. L = b^2 for phi = z^3 on |z| <= b); otherwise M is
  bounded by sup ||d phi / dz|| over D (mean value theorem on the convex box).
- phi depends on w too (a feed-forward that tilts the operating point, coefficients of rdot
  that vary with z): on D x {|w_i| <= wmax} (``certificate.disturbance_bound``),
  ||phi|| <= L ||z|| + L_w ||w|| with L = sup ||d phi/dz||, L_w = sup ||d phi/dw|| (mean
  value theorem on the convex set D x W, phi(0, 0) = 0); the LMI uses
  ||phi||^2 <= 2 L^2 ||z||^2 + 2 L_w^2 ||w||^2, and certify checks wbar <= wmax.

L and L_w are sound interval bounds, with the sampled values beside them.

Applies when z = T(x, r) is affine in x and, together with y = pi(x), determines x
(x = Phi(y, z, r)). States on an invariant manifold (a unit quaternion) are declared in
``certificate.chart`` as functions of the other states (qw = sqrt(1 - qx^2 - qy^2 - qz^2)):
the manifold {x_k = c_k(x_rest)} must be invariant under the FOM for every input (checked
symbolically), and the remaining states must then be determined affinely. The remainder
must not depend on the position y or on r itself. Otherwise the route is refused with the
reason.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from romsynth.core import symbols
from romsynth.model.error_dynamics import RouteRefusal, _disturbance
from romsynth.model.symbolic import SymbolicModel

__all__ = ["LocalErrorDynamics", "local_error_dynamics", "sector_bound", "SectorBounds"]

Matrix = sp.ImmutableMatrix
_SIMPLIFY_OPS = 400


@dataclass(frozen=True)
class LocalErrorDynamics:
    """zdot = A z + E w + phi(z, w) on the domain |z_i| <= bound_i (and |w_i| <= w_bound)."""

    names: tuple[str, ...]
    symbols: tuple[sp.Symbol, ...]
    expressions: tuple[sp.Expr, ...]
    bounds: tuple[sp.Expr, ...]
    A: Matrix
    E: Matrix
    C: Matrix
    phi: Matrix
    M: Matrix | None
    w_kind: str
    w_names: tuple[str, ...]
    default: bool = False
    w_symbols: tuple[sp.Symbol, ...] = ()
    w_bound: sp.Expr | None = None
    chart: tuple[tuple[sp.Symbol, sp.Expr], ...] = ()

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def phi_depends_on_w(self) -> bool:
        return bool(self.phi.free_symbols & set(self.w_symbols))


def local_error_dynamics(model: SymbolicModel) -> LocalErrorDynamics:
    """Derive A, E, C, the remainder phi(z, w) and its factor M(z) (module docstring)."""
    p = model.problem
    declared = p.certificate.error_coordinates
    if not declared or any(c.bound is None for c in declared):
        raise RouteRefusal("the local route needs error coordinates with bounds (the domain D)")
    if model.closed_loop is None:
        raise RouteRefusal("the local route needs the interface as expressions, not a black box")
    r, r_ff = list(p.interface.reference), list(p.interface.feedforward or ())
    z = [c.symbol for c in declared]
    T = sp.Matrix([c.expr for c in declared])
    if r_ff and T.free_symbols & set(r_ff):
        raise RouteRefusal(
            "the error coordinates depend on the feed-forward r_ff: rdot_ff would enter w, "
            "which this version does not bound"
        )
    chart = tuple(p.certificate.chart or ())
    _check_chart_invariant(p, chart)
    inverse = _inverse_map(p, T, z, chart)
    rdot = list(symbols.rates(r))
    G = _error_field(model, T, z, rdot, r_ff, inverse)
    A, E_rdot, E_ff, phi = _split_linear(G, z, rdot, r_ff)
    uses_w = bool(phi.free_symbols & set(rdot + r_ff))
    if uses_w:
        E, w_kind, w_names, w_symbols = _disturbance_in_phi(p, phi, E_rdot, E_ff, r, rdot, r_ff)
    else:
        E, w_kind, w_names = _disturbance(E_rdot, E_ff, r, r_ff)
        w_symbols = tuple(rdot) + (tuple(r_ff) if w_kind == "rdot_and_rff" else ())
    return LocalErrorDynamics(
        names=tuple(s.name for s in z),
        symbols=tuple(z),
        expressions=tuple(T),
        bounds=tuple(c.bound for c in declared),
        A=A,
        E=E,
        C=_output_map(p, r, z, inverse),
        phi=phi,
        M=None if uses_w else _factor(phi, z),
        w_kind=w_kind,
        w_names=w_names,
        w_symbols=w_symbols,
        w_bound=p.certificate.disturbance_bound if uses_w else None,
        chart=chart,
    )


def _error_field(model, T, z, rdot, r_ff, inverse) -> sp.Matrix:
    """zdot = dT/dx f_cl(x) + dT/dr rdot, written in (z, w) by the inverse map."""
    p = model.problem
    x, r = list(p.fom.states), list(p.interface.reference)
    zdot = T.jacobian(x) * sp.Matrix(model.closed_loop) + T.jacobian(r) * sp.Matrix(rdot)
    G = sp.Matrix([_tidy(e.subs(inverse)) for e in zdot])
    outside = G.free_symbols - set(z) - set(rdot + r_ff)
    if outside:
        names = ", ".join(sorted(str(s) for s in outside))
        raise RouteRefusal(
            f"the error dynamics depend on {names}, not on z and w alone: this local route "
            "needs them to depend on the error coordinates and the disturbance only"
        )
    at_zero = {s: 0 for s in z + rdot + r_ff}
    if any(_tidy(e.subs(at_zero)) != 0 for e in G):
        raise RouteRefusal("z = 0 is not an equilibrium of the error dynamics (phi(0) != 0)")
    return G


def _split_linear(G, z, rdot, r_ff) -> tuple[Matrix, Matrix, Matrix, Matrix]:
    """G = A z + E_rdot rdot + E_ff r_ff + phi(z, w): the Jacobians at 0 and the remainder."""
    at_zero = {s: 0 for s in z + rdot + r_ff}
    A = Matrix(G.jacobian(z).subs(at_zero).applyfunc(_tidy))
    E_rdot = Matrix(G.jacobian(rdot).subs(at_zero).applyfunc(_tidy))
    E_ff = Matrix(G.jacobian(r_ff).subs(at_zero).applyfunc(_tidy)) if r_ff else sp.zeros(len(z), 0)
    linear = A * sp.Matrix(z) + E_rdot * sp.Matrix(rdot)
    if r_ff:
        linear += E_ff * sp.Matrix(r_ff)
    return A, E_rdot, E_ff, Matrix((G - linear).applyfunc(_tidy))


def _disturbance_in_phi(p, phi, E_rdot, E_ff, r, rdot, r_ff):
    """E, the kind, names and symbols of w when the remainder phi depends on w (then the
    declared box |w_i| <= disturbance_bound is required)."""
    w_all = rdot + r_ff
    if p.certificate.disturbance_bound is None:
        raise RouteRefusal(
            "the remainder phi depends on w ("
            + ", ".join(sorted(str(s) for s in phi.free_symbols & set(w_all)))
            + "): declare certificate.disturbance_bound, the box |w_i| <= bound over "
            "which it is sector-bounded"
        )
    E = Matrix(Matrix.hstack(E_rdot, E_ff)) if r_ff else E_rdot
    w_kind = "rdot_and_rff" if r_ff else "rdot"
    w_names = tuple(symbols.rate_name(s) for s in r) + tuple(f.name for f in r_ff)
    return E, w_kind, w_names, tuple(w_all) if r_ff else tuple(rdot)


def _output_map(p, r, z, inverse) -> Matrix:
    """C with psi(x) - r = C z exactly (eq. (lyap1) needs it linear)."""
    psi_minus_r = sp.Matrix(p.rom.control_projection - sp.Matrix(r)).subs(inverse)
    C = Matrix(psi_minus_r.jacobian(z))
    if (psi_minus_r - C * sp.Matrix(z)).applyfunc(_tidy) != sp.zeros(len(r), 1):
        raise RouteRefusal("psi(x) - r is not a linear function C z of the error coordinates")
    return C


def _tidy(e: sp.Expr) -> sp.Expr:
    """Expand polynomials; leave other expressions in their given form (sums of squares under
    a root stay squares, which interval arithmetic encloses far better than the expansion),
    simplifying only small ones (simplify is slow on large ones)."""
    if e.is_polynomial(*e.free_symbols):
        return sp.expand(e)
    if sp.count_ops(e) <= _SIMPLIFY_OPS:
        return sp.simplify(e)
    return e


def _check_chart_invariant(p, chart) -> None:
    """d/dt (x_k - c_k(x_rest)) = 0 on the manifold, for every FOM input (open loop)."""
    if not chart:
        return
    x = list(p.fom.states)
    F = dict(zip(x, p.fom.dynamics, strict=True))
    on_manifold = dict(chart)
    for key, c in chart:
        rate = F[key] - sum(sp.diff(c, s) * F[s] for s in x if s != key)
        if sp.simplify(rate.subs(on_manifold)) != 0:
            raise RouteRefusal(
                f"the chart {key} = {sp.sstr(c)} is not invariant under the FOM: "
                f"d/dt ({key} - {sp.sstr(c)}) = {sp.sstr(sp.simplify(rate.subs(on_manifold)))} "
                "on the manifold"
            )


def _inverse_map(p, T, z, chart) -> dict:
    """x = Phi(y, z, r): the charted states from the chart, the rest solved affinely."""
    from romsynth.model.charts import ChartError, inverse_map

    try:
        return inverse_map(p, list(T), list(p.rom.states), z)
    except ChartError as exc:
        raise RouteRefusal(f"the local route needs {exc}") from None


def _factor(phi: Matrix, z: list[sp.Symbol]) -> Matrix | None:
    """M(z) = int_0^1 (d phi/dz)(s z) ds, exact for polynomial phi; None otherwise."""
    if phi.is_zero_matrix:
        return Matrix(sp.zeros(len(phi), len(z)))
    if not all(e.is_polynomial(*z) for e in phi):
        return None
    s = sp.Symbol("_s", positive=True)
    J = phi.jacobian(z).subs({zi: s * zi for zi in z}, simultaneous=True)
    M = Matrix(J.applyfunc(lambda e: sp.expand(sp.integrate(sp.expand(e), (s, 0, 1)))))
    return M


@dataclass(frozen=True)
class SectorBounds:
    """Sound L (for z) and L_w (for w, None when phi does not depend on w) with the samples."""

    z: object
    w: object | None


def _domain_box(dyn: LocalErrorDynamics):
    from romsynth.bounds import Box

    symbols = list(dyn.symbols)
    lows = [-float(b) for b in dyn.bounds]
    highs = [float(b) for b in dyn.bounds]
    if dyn.phi_depends_on_w:
        wmax = float(dyn.w_bound)
        symbols += list(dyn.w_symbols)
        lows += [-wmax] * len(dyn.w_symbols)
        highs += [wmax] * len(dyn.w_symbols)
    return Box(tuple(symbols), tuple(lows), tuple(highs))


def sector_bound(dyn: LocalErrorDynamics, time_limit: float = 60.0, max_boxes: int = 4000):
    """Sound L >= sup ||M(z)||_2 (or sup ||d phi/dz||_2) over D, and L_w when phi uses w.

    Returns None when phi = 0, else :class:`SectorBounds` (``w`` None unless phi depends on
    w, in which case both are suprema over D x {|w_i| <= w_bound}).
    """
    from romsynth.bounds import sup_spectral_norm

    if dyn.phi.is_zero_matrix:
        return None
    box = _domain_box(dyn)
    budget = {"time_limit": time_limit, "max_boxes": max_boxes}
    if not dyn.phi_depends_on_w:
        matrix = dyn.M if dyn.M is not None else Matrix(dyn.phi.jacobian(dyn.symbols))
        return SectorBounds(sup_spectral_norm(matrix, box, quantity="L", **budget), None)
    Jz = Matrix(dyn.phi.jacobian(dyn.symbols))
    Jw = Matrix(dyn.phi.jacobian(dyn.w_symbols))
    return SectorBounds(
        sup_spectral_norm(Jz, box, quantity="L", **budget),
        sup_spectral_norm(Jw, box, quantity="L_w", **budget),
    )


@dataclass(frozen=True)
class RowSectorBounds:
    """|phi_i| <= sum_j L_ij |z_j| + sum_k Lw_ik |w_k| on D (x W): one Bound per entry of
    d phi / d(z, w) (None where the entry is identically zero), by the scalar mean value
    theorem on the convex domain (phi(0, 0) = 0)."""

    z: tuple[tuple[object | None, ...], ...]
    w: tuple[tuple[object | None, ...], ...]

    def matrices(self) -> tuple[list[list[float | None]], list[list[float | None]]]:
        """Sound upper bounds (None: not bounded) for every entry, zero where phi_ij = 0."""

        def up(b):
            return 0.0 if b is None else b.upper

        return [[up(b) for b in row] for row in self.z], [[up(b) for b in row] for row in self.w]


def row_sector_bounds(
    dyn: LocalErrorDynamics, time_limit: float = 10.0, max_boxes: int = 2000
) -> RowSectorBounds:
    """sup over the domain of |d phi_i / d z_j| and |d phi_i / d w_k|, entry by entry."""
    from romsynth.bounds import sup_abs

    box = _domain_box(dyn)
    w = list(dyn.w_symbols) if dyn.phi_depends_on_w else []
    budget = {"time_limit": time_limit, "max_boxes": max_boxes}

    def entry(expr: sp.Expr, name: str):
        if expr == 0:
            return None
        return sup_abs(expr, box, quantity=name, **budget)

    z_rows, w_rows = [], []
    for i, e in enumerate(dyn.phi):
        z_rows.append(tuple(entry(sp.diff(e, s), f"L[{i},{j}]") for j, s in enumerate(dyn.symbols)))
        w_rows.append(tuple(entry(sp.diff(e, s), f"Lw[{i},{k}]") for k, s in enumerate(w)))
    return RowSectorBounds(tuple(z_rows), tuple(w_rows))

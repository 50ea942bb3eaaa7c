"""The error dynamics, rebuilt from the problem (docs/method.md, section 3).

Claims re-checked (condition ``linear_error_dynamics`` of the certificate):

- ``error_dynamics``: zdot = A z + E w, psi(x) - r = C z exactly (LMI route), or
  zdot = A z + E w + phi(z, w) with phi(0, 0) = 0 (local and SOS routes), recomputed by a
  different algorithm than certify's: sympy's ``linear_eq_to_matrix`` and an exact
  pseudo-inverse (:func:`recompute_dynamics`), or x = Phi(y, z, r) by ``linsolve`` on the
  declared chart and differentiation at (0, 0) (:func:`recompute_local`);
- ``chart_invariant``: the declared chart is invariant under the FOM for every input;
- ``matrix_A``, ``matrix_E``, ``matrix_C``: equal to the certificate's exact matrices;
- ``error_coordinates``, ``disturbance_components``, ``disturbance``, ``w_vanishes``: the
  coordinates z, the components and kind of w, and whether w = J_kappa d vanishes (d = 0
  proved) are the problem's.

On the local route the remainder's sector bound is re-bounded while the dynamics are
rebuilt (``romsynth.verify.sector``), before the matrices are compared.

Mirrors ``romsynth.model.error_dynamics`` (LMI route) and ``romsynth.routes.local``
(``local_error_dynamics``): the same quantities, computed independently.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

from romsynth.core import symbols
from romsynth.model.symbolic import SymbolicModel
from romsynth.verify import sector
from romsynth.verify.session import Session

__all__ = ["Dynamics", "check_matrices", "local_inverse"]


@dataclass(frozen=True)
class Dynamics:
    """The error dynamics verify rebuilt (and, on the local route, the confirmed sector)."""

    names: tuple[str, ...]
    T: sp.Matrix
    bounds: tuple[sp.Expr | None, ...]
    A: sp.Matrix
    E: sp.Matrix
    C: sp.Matrix
    kind: str
    vanishes: bool
    sector: Fraction | None = None  # the confirmed sector bound L (local route)
    sector_w: Fraction | None = None  # the confirmed L_w when the remainder depends on w
    w_bound: Fraction | None = None  # the box |w_i| <= w_bound of L and L_w
    phi: sp.Matrix | None = None  # the remainder (local and SOS routes)
    symbols: tuple[sp.Symbol, ...] = ()  # the error coordinates z
    # the confirmed row-wise entries (L, Lw): |phi_i| <= sum_j L_ij |z_j| + sum_k Lw_ik |w_k|
    rows: tuple[tuple[tuple[Fraction, ...], ...], tuple[tuple[Fraction, ...], ...]] | None = None


def _coordinates(model: SymbolicModel) -> tuple[tuple[str, ...], sp.Matrix, tuple]:
    p = model.problem
    declared = p.certificate.error_coordinates
    if declared:
        return (
            tuple(c.symbol.name for c in declared),
            sp.Matrix([c.expr for c in declared]),
            tuple(c.bound for c in declared),
        )
    read = set().union(*(e.free_symbols for e in p.rom.state_projection))
    swap = dict(zip(p.rom.control_projection, p.interface.reference, strict=True))
    names, exprs = [], []
    for s in p.fom.states:
        if s not in read:
            names.append(f"z_{s.name}")
            exprs.append(s - swap[s] if s in swap else s)
    return tuple(names), sp.Matrix(exprs), (None,) * len(names)


def _linear_coefficients(
    vector: sp.Matrix, variables: list[sp.Symbol]
) -> tuple[sp.Matrix, sp.Matrix]:
    """vector = G v + g0 via sympy's linear_eq_to_matrix (raises when not linear)."""
    G, rhs = sp.linear_eq_to_matrix([sp.expand(e) for e in vector], variables)
    return G, -rhs


def _exact_left_solve(rhs: sp.Matrix, basis: sp.Matrix) -> sp.Matrix:
    """X with X basis = rhs, via the pseudo-inverse of basis (full row rank), checked."""
    X = rhs * basis.T * (basis * basis.T).inv()
    if (X * basis - rhs).applyfunc(sp.simplify) != sp.zeros(*rhs.shape):
        raise ValueError("not a function of the error coordinates alone")
    return X.applyfunc(sp.nsimplify)


def _zdot(model: SymbolicModel, T: sp.Matrix) -> tuple[sp.Matrix, list[sp.Symbol]]:
    """zdot = dT/dx F(x, k(x, r, r_ff)) + dT/dr rdot, with rdot free symbols."""
    p = model.problem
    x, r = list(p.fom.states), list(p.interface.reference)
    rdot = list(symbols.rates(r))
    zdot = T.jacobian(x) * sp.Matrix(model.closed_loop) + T.jacobian(r) * sp.Matrix(rdot)
    return zdot, rdot


def _w_kind(E_rdot: sp.Matrix, E_ff: sp.Matrix, r_ff: list) -> tuple[str, sp.Matrix]:
    """The kind of w and its matrix E: J_kappa d (rdot = r_ff cancels), rdot, or both."""
    if r_ff and (E_rdot + E_ff).is_zero_matrix:
        return "jkd", E_rdot
    if not r_ff or E_ff.is_zero_matrix:
        return "rdot", E_rdot
    return "rdot_and_rff", E_rdot.row_join(E_ff)


def recompute_dynamics(model: SymbolicModel) -> Dynamics:
    """LMI route: A, E, C from the exactly linear error dynamics (sympy, pseudo-inverse)."""
    p = model.problem
    if model.closed_loop is None:
        raise ValueError("black-box interface")
    names, T, bounds = _coordinates(model)
    x, r = list(p.fom.states), list(p.interface.reference)
    r_ff = list(p.interface.feedforward or ())
    zdot, rdot = _zdot(model, T)
    zdot = zdot.applyfunc(sp.simplify)
    variables = x + r + r_ff + rdot
    G, g0 = _linear_coefficients(zdot, variables)
    H, h0 = _linear_coefficients(T, variables)
    out, o0 = _linear_coefficients(p.rom.control_projection - sp.Matrix(r), variables)
    k = len(x) + len(r)
    basis = H[:, :k].row_join(h0)
    A = _exact_left_solve(G[:, :k].row_join(g0), basis)
    C = _exact_left_solve(out[:, :k].row_join(o0), basis)
    kind, E = _w_kind(G[:, k + len(r_ff) :], G[:, k : k + len(r_ff)], r_ff)
    vanishes = kind == "jkd" and model.discrepancy.verdict.exact
    return Dynamics(names, T, bounds, A, E, C, kind, vanishes)


def local_inverse(ck: Session, p, T: sp.Matrix, z: list) -> dict:
    """x = Phi(y, z, r): the declared chart (checked invariant here), the rest by linsolve."""
    x = list(p.fom.states)
    chart = dict(p.certificate.chart or ())
    dynamics = dict(zip(x, p.fom.dynamics, strict=True))
    for key, value in chart.items():
        drift = dynamics[key] - sum(sp.diff(value, s) * dynamics[s] for s in x)
        ok = sp.simplify(drift.subs(chart)) == 0
        ck.require(
            "chart_invariant",
            ok,
            f"the manifold {key} = {sp.sstr(value)} is invariant under the FOM for every input"
            if ok
            else f"the chart {key} = {sp.sstr(value)} is not invariant under the FOM",
        )
    rest = [s for s in x if s not in chart]
    y = list(p.rom.states)
    system = [pi - yi for pi, yi in zip(p.rom.state_projection, y, strict=True)]
    system += [t - zi for t, zi in zip(T, z, strict=True)]
    (solution,) = sp.linsolve([e.subs(chart) for e in system], rest)
    inverse = dict(zip(rest, solution, strict=True))
    for key, value in chart.items():
        inverse[key] = value.subs(inverse)
    return inverse


def _local_linear_part(G: sp.Matrix, z: list, rdot: list, r_ff: list):
    """A, E_rdot, E_ff at (0, 0) and the remainder phi = G - (A z + E w) (phi(0, 0) = 0)."""
    w = rdot + r_ff
    if G.free_symbols - set(z) - set(w):
        raise ValueError("the error dynamics depend on more than z and w")
    zero = {s: 0 for s in z + w}
    A = G.jacobian(z).subs(zero).applyfunc(sp.simplify)
    E_rdot = G.jacobian(rdot).subs(zero).applyfunc(sp.simplify)
    E_ff = G.jacobian(r_ff).subs(zero).applyfunc(sp.simplify) if r_ff else sp.zeros(len(z), 0)
    linear = A * sp.Matrix(z) + E_rdot * sp.Matrix(rdot)
    if r_ff:
        linear += E_ff * sp.Matrix(r_ff)
    if any(sp.simplify(e.subs(zero)) != 0 for e in G):
        raise ValueError("z = 0, w = 0 is not an equilibrium of the error dynamics")
    return A, E_rdot, E_ff, G - linear


def recompute_local(ck: Session, model: SymbolicModel, bound_sector: bool = True) -> Dynamics:
    """Local route: A, E at (0, 0) and the remainder phi, by linsolve and differentiation."""
    p = model.problem
    names, T, bounds = _coordinates(model)
    if any(b is None for b in bounds):
        raise ValueError("the local route needs bounded error coordinates")
    r = list(p.interface.reference)
    r_ff = list(p.interface.feedforward or ())
    z = [sp.Symbol(n, real=True) for n in names]
    inverse = local_inverse(ck, p, T, z)
    zdot, rdot = _zdot(model, T)
    A, E_rdot, E_ff, phi = _local_linear_part(zdot.subs(inverse), z, rdot, r_ff)
    C = sp.Matrix(p.rom.control_projection - sp.Matrix(r)).subs(inverse).jacobian(z)
    w = rdot + r_ff
    on_w = bool(phi.free_symbols & set(w))
    if on_w:  # every component of w enters E: the remainder is bounded on the w box too
        kind = "rdot_and_rff" if r_ff else "rdot"
        E = E_rdot.row_join(E_ff) if r_ff else E_rdot
        w_used = w if r_ff else rdot
    else:
        (kind, E), w_used = _w_kind(E_rdot, E_ff, r_ff), []
    vanishes = kind == "jkd" and model.discrepancy.verdict.exact
    phi = phi.applyfunc(lambda e: sp.expand(e) if e.is_polynomial(*z, *w) else e)
    dyn = Dynamics(
        names, T, bounds, sp.Matrix(A), sp.Matrix(E), sp.Matrix(C), kind, vanishes,
        phi=sp.Matrix(phi), symbols=tuple(z),
    )  # fmt: skip
    disturbance_bound = p.certificate.disturbance_bound
    return sector.bound_remainder(ck, dyn, w_used, on_w, bound_sector, disturbance_bound)


def _check_coordinate_record(ck: Session, model: SymbolicModel, dyn: Dynamics) -> None:
    """The error coordinates and the components of w shown are the problem's."""
    shown = [
        {"name": n, "expr": sp.sstr(e), "bound": None if b is None else sp.sstr(b)}
        for n, e, b in zip(dyn.names, dyn.T, dyn.bounds, strict=True)
    ]
    theirs = [dict(c) for c in ck.records["error_coordinates"]]
    ck.require(
        "error_coordinates",
        theirs == shown,
        "the error coordinates shown are the problem's"
        if theirs == shown
        else f"the error coordinates shown differ from the problem's: {shown}",
        "error_coordinates",
    )
    p = model.problem
    r, r_ff = p.interface.reference, p.interface.feedforward or ()
    if dyn.kind == "jkd":
        names = [f"{symbols.rate_name(s)} - {f.name}" for s, f in zip(r, r_ff, strict=True)]
    else:
        names = [symbols.rate_name(s) for s in r]
        names += [f.name for f in r_ff] if dyn.kind == "rdot_and_rff" else []
    components = ck.records["disturbance"].get("components")
    ck.require(
        "disturbance_components",
        components == names,
        f"w = ({', '.join(names)})"
        if components == names
        else f"the components of w shown ({components}) are not ({', '.join(names)})",
        "disturbance.components",
    )


def _compare_matrix(ck: Session, name: str, mine: sp.Matrix) -> None:
    theirs = ck.matrix(name)
    same = mine.shape == theirs.shape and (mine - theirs).is_zero_matrix
    if mine.shape[1] == 0 and theirs.shape[0] == 0:
        same = True
    differs = f"= {mine.tolist()} differs from {theirs.tolist()}"
    ck.require(
        f"matrix_{name}",
        same,
        f"{name} recomputed from the problem " + ("equals the certificate's" if same else differs),
    )


def _check_disturbance(ck: Session, dyn: Dynamics) -> None:
    """The kind of w, and whether it vanishes (d = 0 proved), are the recorded ones."""
    kind = ck.records["disturbance"].get("kind")
    ck.require("disturbance", kind == dyn.kind, f"w = {dyn.kind} (certificate: {kind})")
    said = "w = J_kappa d vanishes: d = 0 proved" if dyn.vanishes else "w does not vanish"
    if ck.negative and "vanishes" not in ck.records["disturbance"]:
        # certify records it with the bounds, after the stages a negative verdict can stop at
        ck.record(
            "w_vanishes",
            True,
            said + " (recomputed; not recorded by a run that stopped before the bounds)",
        )
        return
    claimed = bool(ck.records["disturbance"].get("vanishes"))
    ck.require(
        "w_vanishes",
        claimed == dyn.vanishes,
        said + ("" if claimed == dyn.vanishes else f" (certificate claims vanishes = {claimed})"),
    )


def check_matrices(ck: Session, model: SymbolicModel, bound_sector: bool = True) -> Dynamics:
    """Rebuild the error dynamics and compare them with every record of the certificate."""
    try:
        if ck.proof.linearised:
            dyn = recompute_local(ck, model, bound_sector)
        else:
            dyn = recompute_dynamics(model)
    except ValueError as exc:  # sympy's NonlinearError and NonInvertibleMatrixError included
        ck.require(
            "error_dynamics", False, f"the problem's error dynamics are not exactly linear: {exc}"
        )
    ck.record("error_dynamics", True, f"z = ({', '.join(dyn.names)}), w = {dyn.kind} (recomputed)")
    _check_coordinate_record(ck, model, dyn)
    for name, mine in (("A", dyn.A), ("E", dyn.E), ("C", dyn.C)):
        _compare_matrix(ck, name, mine)
    _check_disturbance(ck, dyn)
    _check_decay_supremum(ck, dyn.A)
    return dyn


def _check_decay_supremum(ck: Session, A: sp.Matrix) -> None:
    """lambda_sup = -2 max Re eig(A): a ``symbolic`` claim is re-derived from the exact
    eigenvalues (sympy's closed forms of A's eigenvalues, their real parts compared at 60
    digits and, when they tie, exactly); a ``sampled`` one is compared with numpy's."""
    q = ck.cert.constant("lambda_sup")
    if q is None:
        return
    values = A.eigenvals() if q.label == "symbolic" else {}
    parts = [sp.re(v) for v in values]
    if q.label == "symbolic" and sum(values.values()) == A.shape[0] and parts:
        top = -2 * max(parts, key=lambda p: sp.N(p, 60))
        from romsynth.spec.expressions import ExpressionError, exact_constant

        try:
            ok = sp.simplify(exact_constant(q.exact) - top) == 0
        except (ExpressionError, TypeError):
            ok = False
        ck.require(
            "lambda_sup",
            ok,
            f"lambda_sup = {q.exact} = -2 max Re eig(A), from A's exact eigenvalues"
            if ok
            else f"lambda_sup = {q.exact} is not -2 max Re eig(A) = {top}",
            "constants[lambda_sup]",
        )
        return
    mine = float(-2 * np.max(np.linalg.eigvals(np.array(A, dtype=float)).real))
    ok = q.label == "sampled" and abs(mine - q.value) <= 1e-9 * max(1.0, abs(mine))
    ck.require(
        "lambda_sup",
        ok,
        f"lambda_sup = {q.value:.9g} = -2 max Re eig(A) (numerical, label sampled)"
        if ok
        else f"lambda_sup = {q.value!r} ({q.label}) is not -2 max Re eig(A) = {mine!r} "
        "(numerical) or not re-derivable exactly",
        "constants[lambda_sup]",
    )

"""``romsynth verify``: an independent checker for certificates.

A certificate is worth what its checker is worth. This module re-establishes every claim
of a ``certificate.json`` from the problem file, without any solver and without trusting
the certificate's derived data. It imports nothing from the synthesis code
(``romsynth.interface``, ``romsynth.routes``, ``romsynth.theorem``, ``romsynth.pipeline``,
``romsynth.core.exact``) and no solver; a test enforces this. What it shares with
``certify`` is the reading of the problem (``romsynth.spec``, ``romsynth.model``), the
filter construction and the sound bounder, which are the objects the certificate speaks
about.

Re-checked, each printed as one line (holds / FAILS, with the numbers):

- the problem file's bytes hash to the certificate's ``problem_sha256``;
- A, E, C recomputed from the problem (by a different algorithm than certify's) equal the
  certificate's exact matrices, and d = 0 when the certificate says delta = 0 was proved;
- both LMIs hold for the certificate's exact P, lambda, gamma, rho with the recorded
  margins (which must not be negative), decided by Sylvester's criterion on exact
  rational minors (python-flint);
- on the local route, the sector bound is re-bounded: the norm bound L (and L_w), or, for
  a row-wise certificate (``local: {sector: rows}``), every claimed entry L_ij >=
  sup |d phi_i / d z_j| (and Lw_ik for w) with the sector LMI rebuilt from those entries
  and the certificate's multipliers tau_i;
- delta, the bounds behind wbar and the ISSf separation are re-bounded with the sound
  bounder over the recorded region Y_cbar and must not exceed the claims; when d reads FOM
  states outside pi(x), delta is re-bounded over Y_cbar x {z'Pz <= beta_cap} (x = Phi(y, z, r)
  rebuilt here, the certificate's exact P and beta_cap), and beta <= beta_cap is required;
- wbar, iota = gamma wbar^2, beta > iota/lambda, the gain condition, the inflation c and
  c <= cbar are re-derived in exact rationals;
- the start lies in W, {z'Pz <= beta} lies inside the declared coordinate bounds, and every
  constant is finite.

Exit codes: 0 when every condition holds, 1 when any fails, 2 on bad input.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import sympy as sp
from flint import fmpq, fmpq_mat

from romsynth.certificate.records import Certificate
from romsynth.core.errors import ProblemError
from romsynth.model.symbolic import SymbolicModel, derive_model
from romsynth.spec.build import load_problem_bytes
from romsynth.verify import claims

__all__ = ["Check", "VerifyReport", "verify"]

VERIFY_TIME = 600.0  # seconds per re-bound: only a safety net, the box budget decides
VERIFY_BOXES = 6000  # twice certify's box budget: re-bounds are never coarser than the claim


@dataclass(frozen=True)
class Check:
    """One re-checked condition."""

    key: str
    holds: bool
    detail: str
    field: str = ""  # the JSON path of the certificate field at fault, when one is


@dataclass(frozen=True)
class VerifyReport:
    """All re-checked conditions; ``ok`` when every one holds."""

    checks: tuple[Check, ...]
    negative: bool = False  # the certificate claims no guarantee; ok = its verdict confirmed

    @property
    def ok(self) -> bool:
        return bool(self.checks) and all(c.holds for c in self.checks)


class _Failed(Exception):
    """A check failed that the later ones depend on."""


class _Checker:
    def __init__(self, cert: Certificate, raw: bytes, problem_path: str, progress) -> None:
        self.cert = cert
        self.raw = raw
        self.problem_path = problem_path
        self.progress = progress
        self.checks: list[Check] = []
        self.negative = False
        self.certificate_path: Path | None = None
        self.derived: list[float] = []  # values verify derived that prose may quote

    def record(self, key: str, holds: bool, detail: str, field: str = "") -> bool:
        check = Check(key, bool(holds), detail, field)
        self.checks.append(check)
        where = f" [{field}]" if field and not holds else ""
        self.progress(f"  [{'holds' if holds else 'FAILS':5}] {key:24} {detail}{where}")
        return check.holds

    def require(self, key: str, holds: bool, detail: str, field: str = "") -> None:
        if not self.record(key, holds, detail, field):
            raise _Failed

    # -- constants from the certificate -----------------------------------------------
    def constant(self, name: str) -> Fraction:
        q = self.cert.constant(name)
        if q is None or q.exact is None:
            self.require(
                f"constant_{name}",
                False,
                f"the certificate has no exact {name}",
                f"constants[{name}].exact",
            )
        return _parse_fraction(q.exact, name)

    def optional(self, name: str) -> Fraction | None:
        q = self.cert.constant(name)
        return None if q is None or q.exact is None else _parse_fraction(q.exact, name)

    def margin(self, key: str) -> Fraction:
        condition = self.cert.condition(key)
        if condition is None or "margin" not in condition.exact:
            self.require(key, False, f"the certificate records no exact margin for {key}")
        value = _parse_fraction(condition.exact["margin"], f"{key} margin")
        if value < 0:  # M <= -margin I with a negative margin proves nothing about M <= 0
            self.require(
                key, False, f"the recorded margin of {key} is negative ({float(value):.6g})"
            )
        return value


def _parse_fraction(text: object, what: str) -> Fraction:
    try:
        value = Fraction(str(text))
    except (ValueError, ZeroDivisionError):
        raise ProblemError(f"{what}: expected an exact rational 'p/q', got {text!r}") from None
    return value


def verify(
    certificate_path: str | Path, problem_path: str | Path, progress: Callable | None = None
) -> VerifyReport:
    """Re-check a certificate against its problem file (see the module docstring).

    Raises
    ------
    ProblemError
        When either file cannot be read or the certificate is malformed (exit code 2).
    """
    progress = progress or (lambda _line: None)
    cert = _read_certificate(certificate_path)
    from romsynth.spec.reading import read_problem_file

    raw = read_problem_file(problem_path)  # regular file, bounded, never blocking
    checker = _Checker(cert, raw, str(problem_path), progress)
    checker.certificate_path = Path(certificate_path)
    with contextlib.suppress(_Failed):  # a failed check that later ones depend on
        _run(checker)
    return VerifyReport(tuple(checker.checks), checker.negative)


def _read_certificate(path: str | Path) -> Certificate:
    """The strict reader (romsynth.certificate.reader): ProblemError names the JSON path."""
    return Certificate.read(path)


# --------------------------------------------------------------------------------- run
def _run(ck: _Checker) -> None:
    cert = ck.cert
    digest = hashlib.sha256(ck.raw).hexdigest()
    ck.require(
        "problem_hash",
        digest == cert.problem_sha256,
        f"sha256 of the problem file {digest[:16]}... "
        + (
            "matches"
            if digest == cert.problem_sha256
            else f"!= certificate {cert.problem_sha256[:16]}..."
        ),
    )
    claims.check_twins(ck)
    claims.check_status(ck)
    if cert.status == "not_certified" and cert.route in ("lmi", "local", "sos"):
        _run_negative(ck)
        return
    ck.require(
        "claims_certified",
        cert.status == "certified",
        f"the certificate's status is '{cert.status}'"
        + ("" if cert.status == "certified" else ": it claims no guarantee, nothing to verify"),
    )
    ck.require(
        "route",
        cert.route in ("lmi", "local", "sos"),
        f"route '{cert.route}' (this checker handles lmi, local and sos)",
    )
    claims.check_labels(ck)
    problem = _with_interface(ck, load_problem_bytes(ck.raw, ck.problem_path))
    model = _derived(problem)
    claims.check_hypotheses(ck, problem, model.discrepancy.verdict.exact)
    dyn = _check_matrices(ck, model, bound_sector=cert.route != "sos")
    P = _check_sos(ck, dyn) if cert.route == "sos" else _check_lmis(ck, model, dyn)
    c = _check_theorem(ck, model, dyn, _claimed_bounds(ck))
    claims.check_sentences(ck, problem, model.undercut, c)
    _check_domain(ck, dyn, P)
    claims.check_prose(ck, ck.derived)
    _check_sector_record(ck, dyn)
    _check_bounds(ck, model, dyn)
    _check_start(ck, model, dyn, P)
    _check_code(ck)


def _check_code(ck: _Checker) -> None:
    """The code folder beside the certificate carries its digest, file by file."""
    from romsynth.certificate.digest import check_code_folder

    if ck.certificate_path is None:
        return
    found = check_code_folder(ck.certificate_path)
    ck.record(
        "code_folder",
        found.ok,
        found.detail if found.present else f"{found.detail}: nothing to compare",
        "code.files" if not found.ok else "",
    )


def _check_sector_record(ck: _Checker, dyn: _Dynamics) -> None:
    """The sector condition shows the confirmed constant (L, or the largest row entry)."""
    if ck.cert.condition("sector_bound") is None:
        return
    if dyn.rows is not None:
        largest = max((v for row in dyn.rows[0] + dyn.rows[1] for v in row), default=Fraction(0))
        if ck.cert.constant("L_rows_max") is not None:
            _same(ck, "L_rows_max", largest, "max_ij L_ij")
        claims.compare_condition(ck, "sector_bound", largest, None)
    elif dyn.sector is not None and ck.cert.constant("L") is not None:
        claims.compare_condition(ck, "sector_bound", ck.constant("L"), None)


@functools.lru_cache(maxsize=16)
def _derived(problem) -> SymbolicModel:
    """The symbolic model of a problem (frozen, so a repeated verify re-derives nothing)."""
    return derive_model(problem)


@functools.lru_cache(maxsize=16)
def _filter_of(problem):
    """The problem's ROM filter, built once per problem (the bounds and the start use it)."""
    from romsynth.filters.problem import problem_filter

    return problem_filter(problem)


def _run_negative(ck: _Checker) -> None:
    """A not-certified certificate: re-establish what its negative verdict rests on.

    The error dynamics it records are recomputed and compared; a failed gain precondition
    (the loop decays no faster than alpha) is decided exactly by the Hurwitz determinants
    of A + (alpha/2) I. Failures that rest on an infeasible SDP or on a fixed point that
    does not close cannot be re-proved without a solver: they are named, not confirmed.
    """
    ck.negative = True
    failing = [c for c in ck.cert.conditions if not c.holds]
    ck.record(
        "negative_verdict",
        bool(failing),
        "the certificate claims no guarantee; it names the failing conditions: "
        + (", ".join(c.key for c in failing) or "none (inconsistent)"),
    )
    if not failing:
        raise _Failed
    keys = {c.key for c in failing}
    if "linear_error_dynamics" in keys or "route" in keys or not ck.cert.matrices.get("A"):
        ck.record(
            "negative_scope",
            True,
            "the verdict rests on a refusal before the error dynamics; nothing more to re-check",
        )
        return
    problem = _with_interface(ck, load_problem_bytes(ck.raw, ck.problem_path))
    model = derive_model(problem)
    dyn = _check_matrices(ck, model, bound_sector=False)
    if "decay_above_alpha" in keys:
        alpha = Fraction(str(problem.safety.alpha))
        hurwitz = _is_hurwitz(
            dyn.A + sp.Rational(alpha.numerator, 2 * alpha.denominator) * sp.eye(dyn.A.shape[0])
        )
        ck.require(
            "decay_above_alpha",
            not hurwitz,
            "confirmed exactly: A + (alpha/2) I is not Hurwitz (its Hurwitz determinants are "
            "not all positive), so no lambda > alpha exists"
            if not hurwitz
            else "NOT confirmed: A + (alpha/2) I is Hurwitz, a decay above alpha exists",
        )
    rest = sorted(keys - {"decay_above_alpha"})
    if rest:
        ck.record(
            "negative_unproved",
            True,
            "not re-provable without a solver (an infeasible SDP, a bound or a fixed point "
            f"that does not close): {', '.join(rest)}",
        )


def _is_hurwitz(M: sp.Matrix) -> bool:
    """All roots in the open left half plane: Routh-Hurwitz on the exact characteristic
    polynomial (leading coefficient 1, every Hurwitz determinant > 0)."""
    lam = sp.Symbol("_s")
    coeffs = [sp.nsimplify(c) for c in sp.Poly(M.charpoly(lam).as_expr(), lam).all_coeffs()]
    n = len(coeffs) - 1
    a = coeffs  # a[0] s^n + a[1] s^(n-1) + ... + a[n]
    if any(c <= 0 for c in a):
        return False
    H = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            k = 2 * (j + 1) - (i + 1)
            if 0 <= k <= n:
                H[i, j] = a[k]
    return all(H[:k, :k].det() > 0 for k in range(1, n + 1))


def _with_interface(ck: _Checker, problem):
    """A synthesized interface is a claim of the certificate: read it with the safe parser."""
    if problem.interface.synthesis is None:
        return problem
    import dataclasses

    from romsynth.core.errors import ExpressionError
    from romsynth.spec.expressions import parse_expression

    texts = ck.cert.interface.get("control")
    if not isinstance(texts, list) or len(texts) != len(problem.fom.inputs):
        ck.require("interface", False, "the certificate does not state the synthesized interface")
    names = {s.name: s for s in problem.fom.states}
    names.update({s.name: s for s in problem.interface.reference})
    names.update({s.name: s for s in problem.interface.feedforward or ()})
    try:
        control = sp.ImmutableMatrix([parse_expression(t, names) for t in texts])
    except ExpressionError as exc:
        ck.require("interface", False, f"the certificate's interface does not parse: {exc}")
    ck.record(
        "interface", True, f"synthesized ({ck.cert.interface.get('method')}): " + "; ".join(texts)
    )
    interface = dataclasses.replace(problem.interface, control=control)
    return dataclasses.replace(problem, interface=interface)


# ------------------------------------------------------------------- error dynamics
@dataclass(frozen=True)
class _Dynamics:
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


def _recompute_dynamics(model: SymbolicModel) -> _Dynamics:
    p = model.problem
    if model.closed_loop is None:
        raise ValueError("black-box interface")
    names, T, bounds = _coordinates(model)
    x, r = list(p.fom.states), list(p.interface.reference)
    r_ff = list(p.interface.feedforward or ())
    rdot = [sp.Symbol(f"{s.name}_dot", real=True) for s in r]
    zdot = T.jacobian(x) * sp.Matrix(model.closed_loop) + T.jacobian(r) * sp.Matrix(rdot)
    zdot = zdot.applyfunc(sp.simplify)
    variables = x + r + r_ff + rdot
    G, g0 = _linear_coefficients(zdot, variables)
    H, h0 = _linear_coefficients(T, variables)
    out, o0 = _linear_coefficients(p.rom.control_projection - sp.Matrix(r), variables)
    k = len(x) + len(r)
    basis = H[:, :k].row_join(h0)
    A = _exact_left_solve(G[:, :k].row_join(g0), basis)
    C = _exact_left_solve(out[:, :k].row_join(o0), basis)
    E_ff, E_rdot = G[:, k : k + len(r_ff)], G[:, k + len(r_ff) :]
    if r_ff and (E_rdot + E_ff).is_zero_matrix:
        kind, E = "jkd", E_rdot
    elif not r_ff or E_ff.is_zero_matrix:
        kind, E = "rdot", E_rdot
    else:
        kind, E = "rdot_and_rff", E_rdot.row_join(E_ff)
    vanishes = kind == "jkd" and model.discrepancy.verdict.exact
    return _Dynamics(names, T, bounds, A, E, C, kind, vanishes)


def _recompute_local(ck: _Checker, model: SymbolicModel, bound_sector: bool = True) -> _Dynamics:
    """Local route: A, E at (0, 0) and the remainder phi, by linsolve and differentiation."""
    import dataclasses

    p = model.problem
    names, T, bounds = _coordinates(model)
    if any(b is None for b in bounds):
        raise ValueError("the local route needs bounded error coordinates")
    x, r = list(p.fom.states), list(p.interface.reference)
    r_ff = list(p.interface.feedforward or ())
    z = [sp.Symbol(n, real=True) for n in names]
    inverse = _local_inverse(ck, p, T, z)
    rdot = [sp.Symbol(f"{s.name}_dot", real=True) for s in r]
    zdot = T.jacobian(x) * sp.Matrix(model.closed_loop) + T.jacobian(r) * sp.Matrix(rdot)
    G = zdot.subs(inverse)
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
    phi = G - linear
    if any(sp.simplify(e.subs(zero)) != 0 for e in G):
        raise ValueError("z = 0, w = 0 is not an equilibrium of the error dynamics")
    C = sp.Matrix(p.rom.control_projection - sp.Matrix(r)).subs(inverse).jacobian(z)
    on_w = bool(phi.free_symbols & set(w))
    if on_w:
        kind = "rdot_and_rff" if r_ff else "rdot"
        E = E_rdot.row_join(E_ff) if r_ff else E_rdot
        w_used = w if r_ff else rdot
    elif r_ff and (E_rdot + E_ff).is_zero_matrix:
        kind, E, w_used = "jkd", E_rdot, []
    elif not r_ff or E_ff.is_zero_matrix:
        kind, E, w_used = "rdot", E_rdot, []
    else:
        kind, E, w_used = "rdot_and_rff", E_rdot.row_join(E_ff), []
    dyn = _Dynamics(
        names,
        T,
        bounds,
        sp.Matrix(A),
        sp.Matrix(E),
        sp.Matrix(C),
        kind,
        kind == "jkd" and model.discrepancy.verdict.exact,
    )
    phi = phi.applyfunc(lambda e: sp.expand(e) if e.is_polynomial(*z, *w) else e)
    dyn = dataclasses.replace(dyn, phi=sp.Matrix(phi), symbols=tuple(z))
    if bound_sector and _row_certificate(ck):
        return _row_sector(ck, dyn, z, w_used, p.certificate.disturbance_bound)
    if not bound_sector or phi.applyfunc(sp.simplify).is_zero_matrix:
        return dataclasses.replace(dyn, sector=Fraction(0))
    if on_w:
        return _joint_sector(ck, dyn, phi, z, w_used, bounds, p.certificate.disturbance_bound)
    return dataclasses.replace(dyn, sector=_z_sector(ck, phi, z, bounds))


def _local_inverse(ck: _Checker, p, T: sp.Matrix, z: list) -> dict:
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


def _z_sector(ck: _Checker, phi: sp.Matrix, z: list, bounds) -> Fraction | None:
    """phi(z) = M(z) z with M the mean of d phi/dz along [0, z] (or sup ||d phi/dz||)."""
    from romsynth.verify.enclose import enclosing_interval, sup_spectral_norm

    if all(e.is_polynomial(*z) for e in phi):
        s = sp.Symbol("_t", positive=True)
        jac = phi.jacobian(z).subs({zi: s * zi for zi in z}, simultaneous=True)
        M = jac.applyfunc(lambda e: sp.integrate(sp.expand(e), (s, 0, 1)))
    else:
        M = phi.jacobian(z)
    box = {}
    for zi, b in zip(z, bounds, strict=True):
        top = enclosing_interval(b)[1]
        box[zi] = (-top, top)
    claim = ck.optional("L")
    # the box budget of the shared bounder's default: re-bounds are never coarser
    result = sup_spectral_norm(M, box, time_limit=VERIFY_TIME, max_boxes=20_000, target=claim)
    return _confirm_sector(ck, "L", "sup ||phi||/||z||", result)


def _confirm_sector(ck: _Checker, name: str, what: str, result) -> Fraction | None:
    claimed = ck.optional(name)
    holds = result.upper is not None and claimed is not None and Fraction(result.upper) <= claimed
    shown = None if claimed is None else float(claimed)
    upper = None if result.upper is None else float(result.upper)
    ck.require(
        "sector_bound" if name == "L" else "sector_bound_w",
        holds,
        f"re-bounded: {what} <= {upper} <= claimed {name} = {shown}"
        if holds
        else f"cannot confirm the claimed sector bound {name} = {shown}: the recomputed sound "
        f"bound is {upper} (sampled {result.sampled})",
    )
    return claimed


def _joint_sector(ck: _Checker, dyn: _Dynamics, phi, z, w, bounds, w_bound) -> _Dynamics:
    """||phi|| <= L ||z|| + L_w ||w|| on D x {|w_i| <= w_bound} (mean value theorem)."""
    import dataclasses

    from romsynth.verify.enclose import enclosing_interval, sup_spectral_norm

    if w_bound is None:
        raise ValueError("the remainder depends on w but no disturbance_bound is declared")
    wmax = float(w_bound)
    box = {}
    for s, b in zip(list(z) + list(w), list(bounds) + [w_bound] * len(w), strict=True):
        top = enclosing_interval(b)[1]
        box[s] = (-top, top)
    # the box budget of the shared bounder's default: re-bounds are never coarser
    budget = {"time_limit": VERIFY_TIME, "max_boxes": 20_000}
    Lz = sup_spectral_norm(phi.jacobian(z), box, target=ck.optional("L"), **budget)
    Lw = sup_spectral_norm(phi.jacobian(w), box, target=ck.optional("L_w"), **budget)
    return dataclasses.replace(
        dyn,
        sector=_confirm_sector(ck, "L", "sup ||d phi/dz||", Lz),
        sector_w=_confirm_sector(ck, "L_w", "sup ||d phi/dw||", Lw),
        w_bound=Fraction(wmax),
    )


def _row_certificate(ck: _Checker) -> bool:
    """The certificate claims the row-wise sector bound (``local: {sector: rows}``)."""
    condition = ck.cert.condition("lyap2")
    taus = condition is not None and "taus" in condition.exact
    return ck.cert.route == "local" and ("L_rows" in ck.cert.matrices or taus)


def _row_sector(ck: _Checker, dyn: _Dynamics, z: list, w: list, w_bound) -> _Dynamics:
    """|phi_i| <= sum_j L_ij |z_j| + sum_k Lw_ik |w_k| on D (x {|w_k| <= w_bound}).

    The scalar mean value theorem on the convex box, with phi(0, 0) = 0: every claimed entry
    must be >= a recomputed sound bound of sup |d phi_i / d z_j| (resp. w_k). The record
    ``matrices.L_rows`` has one row per phi_i: the z columns, then the w columns (present
    only when phi depends on w); an entry whose derivative is identically 0 is recorded 0.
    """
    import dataclasses

    from romsynth.verify.enclose import enclosing_interval

    p, q = len(z), len(w)
    rows = (ck.cert.matrices.get("L_rows") or {}).get("exact")
    shape_ok = (
        isinstance(rows, list)
        and len(rows) == p
        and all(isinstance(row, list) and len(row) == p + q for row in rows)
    )
    if not shape_ok:
        ck.require(
            "sector_bound",
            False,
            f"the certificate has no exact {p}x{p + q} matrix L_rows (one row per phi_i, "
            f"{p} z columns" + (f" then {q} w columns)" if q else ")"),
        )
    claims = [
        [_parse_fraction(v, f"L_rows[{i}][{j}]") for j, v in enumerate(row)]
        for i, row in enumerate(rows)
    ]
    if q and w_bound is None:
        ck.require("sector_bound_w", False, "the remainder depends on w but no disturbance_bound")
    wmax = sp.S(w_bound) if q else sp.Integer(0)  # a loaded number, never text
    box = {}
    for s, b in zip(list(z) + list(w), list(dyn.bounds) + [wmax] * q, strict=True):
        top = enclosing_interval(b)[1]
        box[s] = (-top, top)
    phi = dyn.phi
    Lz = _confirm_rows(ck, "sector_bound", "L", "z", phi, z, [r[:p] for r in claims], box)
    Lw = (
        _confirm_rows(ck, "sector_bound_w", "Lw", "w", phi, w, [r[p:] for r in claims], box)
        if q
        else tuple(() for _ in range(p))
    )
    return dataclasses.replace(
        dyn,
        rows=(Lz, Lw),
        sector=max((v for row in Lz + Lw for v in row), default=Fraction(0)),
        w_bound=_rational_below(wmax) if q else None,
    )


def _rational_below(value: sp.Expr) -> Fraction:
    """A rational <= value, exact for rationals (wbar <= it implies wbar <= value)."""
    if value.is_Rational:
        return Fraction(int(value.p), int(value.q))
    return Fraction(math.nextafter(float(value), -math.inf))


def _confirm_rows(
    ck: _Checker, key: str, name: str, var: str, phi: sp.Matrix, variables: list, claims, box
) -> tuple[tuple[Fraction, ...], ...]:
    """Every claimed entry >= the recomputed sound bound of sup |d phi_i / d v_j| (one record;
    the first failing entry is named with both numbers)."""
    from romsynth.verify.enclose import sup_abs

    def bound(expr: sp.Expr, label: str, rel_tol: float, claim: Fraction):
        return sup_abs(
            expr,
            box,
            time_limit=VERIFY_TIME,
            max_boxes=VERIFY_BOXES,
            rel_tol=rel_tol,
            target=claim,
        )

    bounded, zeros, worst = 0, 0, None
    for i, e in enumerate(phi):
        for j, s in enumerate(variables):
            claim = claims[i][j]
            entry = f"{name}[{i},{j}] (d phi_{i} / d {s.name})"
            d = sp.diff(e, s)
            d = sp.expand(d) if d.is_polynomial(*box) else d
            if d == 0:
                if claim != 0:
                    ck.require(
                        key,
                        False,
                        f"{entry}: the derivative is identically 0, so the entry is recorded "
                        f"0, but the certificate claims {float(claim):.6g}",
                    )
                zeros += 1
                continue
            result = bound(d, entry, 1e-3, claim)
            if result.upper is None or Fraction(result.upper) > claim:
                result = bound(d, entry, 1e-7, claim)  # tighter before rejecting a close claim
            upper = None if result.upper is None else float(result.upper)
            holds = upper is not None and Fraction(upper) <= claim
            if not holds and claim == 0 and sp.simplify(d) == 0:
                zeros += 1  # identically 0 once simplified: 0 is exact
                continue
            if not holds:
                if result.sampled is not None and result.sampled > float(claim):
                    why = (
                        f"violated: |d phi_{i} / d {s.name}| reaches {result.sampled:.6g} at "
                        f"{tuple(round(v, 6) for v in result.witness)}"
                    )
                else:
                    why = f"not confirmed: the sound bound is {upper}"
                ck.require(
                    key,
                    False,
                    f"{entry}: claimed {float(claim):.6g}, recomputed sound bound "
                    f"{'none' if upper is None else f'{upper:.6g}'} ({why})",
                )
            bounded += 1
            ratio = Fraction(result.upper) / claim if claim else Fraction(0)
            if worst is None or ratio > worst[0]:
                worst = (ratio, entry, upper, claim)
    detail = (
        f"re-bounded entry by entry: {bounded} entries sup |d phi_i / d {var}_j| "
        f"<= claimed {name}_ij"
        + (f", {zeros} identically 0 (claimed 0)" if zeros else "")
        + (
            f"; closest {worst[1]}: {worst[2]:.6g} <= {float(worst[3]):.6g}"
            if worst is not None
            else ""
        )
    )
    ck.record(key, True, detail)
    return tuple(tuple(row) for row in claims)


def _exact_left_solve(rhs: sp.Matrix, basis: sp.Matrix) -> sp.Matrix:
    """X with X basis = rhs, via the pseudo-inverse of basis (full row rank), checked."""
    X = rhs * basis.T * (basis * basis.T).inv()
    if (X * basis - rhs).applyfunc(sp.simplify) != sp.zeros(*rhs.shape):
        raise ValueError("not a function of the error coordinates alone")
    return X.applyfunc(sp.nsimplify)


def _check_coordinate_record(ck: _Checker, model: SymbolicModel, dyn: _Dynamics) -> None:
    """The error coordinates and the components of w shown are the problem's."""
    shown = [
        {"name": n, "expr": sp.sstr(e), "bound": None if b is None else sp.sstr(b)}
        for n, e, b in zip(dyn.names, dyn.T, dyn.bounds, strict=True)
    ]
    theirs = [dict(c) for c in ck.cert.error_coordinates]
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
        names = [f"{s.name}_dot - {f.name}" for s, f in zip(r, r_ff, strict=True)]
    else:
        names = [f"{s.name}_dot" for s in r]
        names += [f.name for f in r_ff] if dyn.kind == "rdot_and_rff" else []
    components = ck.cert.disturbance.get("components")
    ck.require(
        "disturbance_components",
        components == names,
        f"w = ({', '.join(names)})"
        if components == names
        else f"the components of w shown ({components}) are not ({', '.join(names)})",
        "disturbance.components",
    )


def _cert_matrix(ck: _Checker, name: str) -> sp.Matrix:
    record = ck.cert.matrices.get(name)
    if not record or "exact" not in record:
        ck.require(f"matrix_{name}", False, f"the certificate has no exact matrix {name}")
    rows = record["exact"]
    return (
        sp.Matrix([[sp.Rational(str(v)) for v in row] for row in rows]) if rows else sp.zeros(0, 0)
    )


def _check_matrices(ck: _Checker, model: SymbolicModel, bound_sector: bool = True) -> _Dynamics:
    try:
        if ck.cert.route in ("local", "sos"):
            dyn = _recompute_local(ck, model, bound_sector)
        else:
            dyn = _recompute_dynamics(model)
    except ValueError as exc:  # sympy's NonlinearError and NonInvertibleMatrixError included
        ck.require(
            "error_dynamics", False, f"the problem's error dynamics are not exactly linear: {exc}"
        )
    ck.record("error_dynamics", True, f"z = ({', '.join(dyn.names)}), w = {dyn.kind} (recomputed)")
    _check_coordinate_record(ck, model, dyn)
    for name in ("A", "E", "C"):
        mine = getattr(dyn, name)
        theirs = _cert_matrix(ck, name)
        same = (
            mine.shape == theirs.shape and (mine - theirs).is_zero_matrix
            if mine.shape == theirs.shape
            else False
        )
        if mine.shape[1] == 0 and theirs.shape[0] == 0:
            same = True
        ck.require(
            f"matrix_{name}",
            same,
            f"{name} recomputed from the problem "
            + (
                "equals the certificate's"
                if same
                else f"= {mine.tolist()} differs from {theirs.tolist()}"
            ),
        )
    kind = ck.cert.disturbance.get("kind")
    ck.require("disturbance", kind == dyn.kind, f"w = {dyn.kind} (certificate: {kind})")
    if ck.negative and "vanishes" not in ck.cert.disturbance:
        # certify records it with the bounds, after the stages a negative verdict can stop at
        ck.record(
            "w_vanishes",
            True,
            ("w = J_kappa d vanishes: d = 0 proved" if dyn.vanishes else "w does not vanish")
            + " (recomputed; not recorded by a run that stopped before the bounds)",
        )
        return dyn
    claimed = bool(ck.cert.disturbance.get("vanishes"))
    ck.require(
        "w_vanishes",
        claimed == dyn.vanishes,
        ("w = J_kappa d vanishes: d = 0 proved" if dyn.vanishes else "w does not vanish")
        + ("" if claimed == dyn.vanishes else f" (certificate claims vanishes = {claimed})"),
    )
    return dyn


# ------------------------------------------------------------------------------ LMIs
def _fq(value: Fraction | sp.Rational) -> fmpq:
    value = Fraction(str(value)) if not isinstance(value, Fraction) else value
    return fmpq(value.numerator, value.denominator)


def _flint(m: sp.Matrix) -> fmpq_mat:
    return (
        fmpq_mat([[_fq(sp.Rational(v)) for v in row] for row in m.tolist()])
        if m.rows
        else fmpq_mat(0, 0)
    )


def _positive_definite(m: fmpq_mat) -> tuple[bool, int | None]:
    """Sylvester's criterion: every leading principal minor > 0 (exact)."""
    n = m.nrows()
    for k in range(1, n + 1):
        minor = fmpq_mat([[m[i, j] for j in range(k)] for i in range(k)]).det()
        if minor <= 0:
            return False, k
    return True, None


def _identity(n: int) -> fmpq_mat:
    return fmpq_mat([[fmpq(int(i == j)) for j in range(n)] for i in range(n)])


#: A recorded margin must be within this relative distance of verify's own estimate of the
#: best margin (the extreme eigenvalue): a margin shown is the margin, not a weaker number.
MARGIN_REL_TOL = 2e-3


def _margin_is_the_margin(
    ck: _Checker, key: str, S: fmpq_mat, claimed: Fraction, field: str | None = None
) -> None:
    """The claimed margin m of S >= m I is (to MARGIN_REL_TOL) the smallest eigenvalue of S.

    The exact check proves S - m I > 0, so m is at most the true margin; the floating-point
    eigenvalue shows it is not much less. The value shown is then the value proved."""
    import numpy as np

    values = np.linalg.eigvalsh(
        np.array([[float(S[i, j]) for j in range(S.ncols())] for i in range(S.nrows())])
    )
    best = float(values.min())
    scale = float(np.abs(values).max()) or 1.0
    ok = float(claimed) >= best * (1 - MARGIN_REL_TOL) - 1e-12 * scale
    ck.record(  # later checks do not depend on it: record, and go on
        f"{key}_margin",
        ok,
        f"the recorded margin {float(claimed):.6g} is the margin ({best:.6g}, to "
        f"{MARGIN_REL_TOL:g} relative)"
        if ok
        else f"the recorded margin {float(claimed):.6g} understates the margin {best:.6g} of "
        f"{key}: the number shown is not the number proved",
        field or f"conditions[{key}].margin",
    )
    if field is None:
        value = {"lyap1": "rho", "lyap2": "lambda"}[key]
        claims.compare_condition(ck, key, ck.constant(value), None)


def _require_positive_definite(ck: _Checker, P: fmpq_mat) -> None:
    """V = z'Pz >= 0 with Omega_beta bounded (Definition 1): P > 0, exactly (Sylvester)."""
    ok, index = _positive_definite(P)
    ck.require(
        "P_positive_definite",
        ok,
        "P is symmetric positive definite (exact leading minors)"
        if ok
        else f"P is not positive definite: leading minor {index} is not positive",
        "matrices.P.exact",
    )


def _check_lmis(ck: _Checker, model: SymbolicModel, dyn: _Dynamics) -> fmpq_mat:
    P_sym = _cert_matrix(ck, "P")
    ck.require(
        "P_symmetric",
        P_sym == P_sym.T and P_sym.shape[0] == len(dyn.names),
        f"P is a symmetric {P_sym.shape[0]}x{P_sym.shape[1]} rational matrix",
    )
    P = _flint(P_sym)
    _require_positive_definite(ck, P)
    A, C = _flint(dyn.A), _flint(dyn.C)
    lam, gamma, rho = ck.constant("lambda"), ck.constant("gamma"), ck.constant("rho")
    top = A.transpose() * P + P * A + P * _fq(lam)
    form = "[[A'P + PA + lambda P, PE], [E'P, -gamma I]]"
    if dyn.rows is not None:
        M, taus = _row_sector_matrix(ck, dyn, P, top, gamma)
        form = (
            "the row-wise sector LMI "
            + (
                "[[A'P + PA + lambda P + Dz, P], [P, -diag(tau)]]"
                if M.nrows() == 2 * P.nrows()
                else "[[A'P + PA + lambda P + Dz, PE, P], [E'P, Dw - gamma I, 0], "
                "[P, 0, -diag(tau)]]"
            )
            + " (tau = "
            + ", ".join(f"{float(t):.6g}" for t in taus)
            + ")"
        )
    elif dyn.sector:
        M = _sector_matrix(ck, dyn, P, top, gamma)
    elif dyn.vanishes:
        M = top
    else:
        E = _flint(dyn.E)
        PE = P * E
        q = dyn.E.shape[1]
        M = _block(top, PE, PE.transpose(), _identity(q) * (-_fq(gamma)))
    n = M.nrows()
    m2 = ck.margin("lyap2")
    ok, index = _positive_definite(M * (-1) - _identity(n) * _fq(m2))
    ck.require(
        "lyap2",
        ok,
        f"{form} <= -{float(m2):.3g} I with lambda = "
        f"{float(lam):.6g}, gamma = {float(gamma):.6g} (exact minors"
        + ("" if ok else f"; leading minor {index} is not positive")
        + ")",
    )
    _margin_is_the_margin(ck, "lyap2", M * (-1), m2)
    m1 = ck.margin("lyap1")
    ok, index = _positive_definite(
        P - C.transpose() * C * _fq(rho) - _identity(P.nrows()) * _fq(m1)
    )
    ck.require(
        "lyap1",
        ok,
        f"P - rho C'C >= {float(m1):.3g} I with rho = {float(rho):.6g} (exact minors"
        + ("" if ok else f"; leading minor {index} is not positive")
        + ")",
    )
    _margin_is_the_margin(ck, "lyap1", P - C.transpose() * C * _fq(rho), m1)
    return P


def _cert_polynomial(ck: _Checker, variables) -> sp.Poly:
    """V(z) from the certificate's monomials and exact coefficients (no text parsing)."""
    record = ck.cert.matrices.get("V") or {}
    monomials, coefficients = record.get("monomials"), record.get("exact")
    ok = (
        isinstance(monomials, list)
        and isinstance(coefficients, list)
        and len(monomials) == len(coefficients)
        and all(
            isinstance(m, list)
            and len(m) == len(variables)
            and all(isinstance(e, int) and 0 <= e <= 64 for e in m)
            for m in monomials
        )
    )
    ck.require("V_polynomial", ok, "V(z) is recorded as exact monomials and coefficients")
    terms = {
        tuple(m): _rational(_parse_fraction(c, "V"))
        for m, c in zip(monomials, coefficients, strict=True)
    }
    return sp.Poly.from_dict(terms, *variables, domain=sp.QQ)


def _rational(f: Fraction) -> sp.Rational:
    return sp.Rational(f.numerator, f.denominator)


def _gram_poly(ck: _Checker, record: dict, variables, name: str) -> tuple[sp.Poly, fmpq_mat]:
    """m'Gm for a recorded Gram certificate, and G (exact), after shape checks."""
    basis, rows = record.get("basis"), record.get("exact")
    n = len(variables)
    ok = (
        isinstance(basis, list)
        and isinstance(rows, list)
        and len(rows) == len(basis)
        and all(isinstance(m, list) and len(m) == n for m in basis)
        and all(isinstance(e, int) and 0 <= e <= 64 for m in basis for e in m)
        and all(isinstance(row, list) and len(row) == len(basis) for row in rows)
    )
    where = f"matrices.sos.{name}".replace("sos.s_", "sos.multipliers.")
    ck.require(f"gram_{name}", ok, f"the Gram certificate of {name} is well formed", where)
    G = [[_parse_fraction(v, f"{name} Gram") for v in row] for row in rows]
    symmetric = all(G[i][j] == G[j][i] for i in range(len(G)) for j in range(len(G)))
    ck.require(
        f"gram_{name}", symmetric, f"the Gram matrix of {name} is symmetric", f"{where}.exact"
    )
    G_exact = _flint(sp.Matrix(G).applyfunc(_rational_any))
    margin = _parse_fraction(record.get("margin", "0"), f"{name} Gram margin")
    path = f"{where}.margin"
    ck.require(
        f"gram_{name}",
        margin >= 0 and _psd_exact(G_exact - _identity(len(G)) * _fq(margin)),
        f"the Gram matrix of {name} is >= {float(margin):.3g} I (exact)",
        path,
    )
    _margin_is_the_margin(ck, f"gram_{name}", G_exact, margin, path)
    m = [sp.Mul(*[v**e for v, e in zip(variables, mono, strict=True)]) for mono in basis]
    expr = sum(
        (_rational(G[i][j]) * m[i] * m[j] for i in range(len(m)) for j in range(len(m))),
        sp.Integer(0),
    )
    return sp.Poly(expr, *variables, domain=sp.QQ), _flint(sp.Matrix(G).applyfunc(_rational_any))


def _rational_any(v) -> sp.Rational:
    return v if isinstance(v, sp.Rational) else _rational(Fraction(v))


def _psd_exact(G: fmpq_mat) -> bool:
    """Exact PSD test by symmetric elimination: a zero pivot needs a zero row (LDL')."""
    n = G.nrows()
    M = [[G[i, j] for j in range(n)] for i in range(n)]
    active = list(range(n))
    while active:
        k = max(active, key=lambda i: M[i][i])  # the largest diagonal entry as pivot
        pivot = M[k][k]
        if pivot < 0:
            return False
        if pivot == 0:
            return all(M[i][j] == 0 for i in active for j in active)
        active.remove(k)
        for i in active:
            factor = M[i][k] / pivot
            for j in active:
                M[i][j] -= factor * M[k][j]
    return True


def _check_sos(ck: _Checker, dyn: _Dynamics) -> fmpq_mat:
    """SOS route: both polynomial identities with their Gram certificates, exactly."""
    z = list(dyn.symbols)
    n = len(z)
    P_sym = _cert_matrix(ck, "P")
    ck.require("P_symmetric", P_sym == P_sym.T and P_sym.shape[0] == n, "P_low is symmetric")
    V = _cert_polynomial(ck, z)
    sos = ck.cert.matrices.get("sos") or {}
    lam, gamma, rho = ck.constant("lambda"), ck.constant("gamma"), ck.constant("rho")
    zPz = sp.Poly((sp.Matrix(z).T * P_sym * sp.Matrix(z))[0, 0], *z, domain=sp.QQ)
    g1, G1 = _gram_poly(ck, sos.get("lyap1") or {}, z, "lyap1")
    ok1 = (V - zPz - g1).is_zero and _psd_exact(G1)
    C = _flint(dyn.C)
    m1 = ck.margin("lyap1")
    P = _flint(P_sym)
    _require_positive_definite(ck, P)
    _margin_is_the_margin(ck, "lyap1", P - C.transpose() * C * _fq(rho), m1)
    ok_m, _ = _positive_definite(P - C.transpose() * C * _fq(rho) - _identity(n) * _fq(m1))
    ck.require(
        "lyap1",
        ok1 and ok_m,
        "V - z'Pz = m'Gm with G PSD and P - rho C'C >= margin I (exact)"
        if ok1 and ok_m
        else "lyap1 does not hold exactly for the recorded V, P and Gram matrix",
    )
    q = 0 if dyn.vanishes else dyn.E.shape[1]
    w = [sp.Symbol(f"_w{j}", real=True) for j in range(q)]
    zw = z + w
    f = dyn.A * sp.Matrix(z) + dyn.phi
    flow = f + (dyn.E * sp.Matrix(w) if q else sp.zeros(n, 1))
    Ve = V.as_expr()
    p2 = -sum((sp.diff(Ve, z[k]) * flow[k] for k in range(n)), sp.Integer(0))
    p2 += -_rational(lam) * Ve + _rational(gamma) * sum((wj**2 for wj in w), sp.Integer(0))
    ok_s = True
    for key, record in (sos.get("multipliers") or {}).items():
        k = int(key)
        bound = dyn.bounds[k] if 0 <= k < n else None
        if bound is None:
            ck.require("multipliers", False, f"a multiplier for the unbounded coordinate {k}")
        s_k, G_k = _gram_poly(ck, record, zw, f"s_{k}")
        ok_s = ok_s and _psd_exact(G_k)
        p2 -= s_k.as_expr() * (sp.Rational(bound) ** 2 - z[k] ** 2)
    g2, G2 = _gram_poly(ck, sos.get("lyap2") or {}, zw, "lyap2")
    m2 = ck.margin("lyap2")
    _margin_is_the_margin(ck, "lyap2", G2, m2)
    shifted = G2 - _identity(G2.nrows()) * _fq(m2)
    ok2 = ok_s and (sp.Poly(sp.expand(p2), *zw, domain=sp.QQ) - g2).is_zero and _psd_exact(shifted)
    ck.require(
        "lyap2",
        ok2,
        f"-grad V . (f + E w) - lambda V + gamma ||w||^2 - sum s_i (b_i^2 - z_i^2) = m'Gm, G "
        f"and every s_i's Gram PSD (exact; lambda = {float(lam):.6g}, gamma = "
        f"{float(gamma):.6g})"
        if ok2
        else "lyap2 does not hold exactly for the recorded V, gamma, multipliers and Gram",
    )
    return P


def _sector_matrix(ck: _Checker, dyn: _Dynamics, P: fmpq_mat, top: fmpq_mat, gamma) -> fmpq_mat:
    """[[top + tau L^2 I, PE, P], [E'P, -gamma I, 0], [P, 0, -tau I]] (S-procedure form)."""
    condition = ck.cert.condition("lyap2")
    tau = _parse_fraction((condition.exact if condition else {}).get("tau"), "tau")
    p = P.nrows()
    joint = dyn.sector_w is not None
    factor = 2 if joint else 1  # ||phi||^2 <= 2 L^2 ||z||^2 + 2 L_w^2 ||w||^2
    top = top + _identity(p) * (_fq(tau) * _fq(dyn.sector) * _fq(dyn.sector) * factor)
    corner = _identity(p) * (-_fq(tau))
    if joint:
        gamma = gamma - 2 * tau * dyn.sector_w * dyn.sector_w
    if dyn.vanishes or dyn.E.shape[1] == 0:
        return _block(top, P, P, corner)
    E = _flint(dyn.E)
    PE = P * E
    q = dyn.E.shape[1]
    zero = fmpq_mat(q, p)
    del zero
    left = _block(top, PE, PE.transpose(), _identity(q) * (-_fq(gamma)))
    column = fmpq_mat(
        [[P[i, j] for j in range(p)] for i in range(p)] + [[fmpq(0)] * p for _ in range(q)]
    )
    return _block(left, column, column.transpose(), corner)


def _row_sector_matrix(
    ck: _Checker, dyn: _Dynamics, P: fmpq_mat, top: fmpq_mat, gamma: Fraction
) -> tuple[fmpq_mat, list[Fraction]]:
    """[[top + Dz, PE, P], [E'P, Dw - gamma I, 0], [P, 0, -diag(tau)]] (row-wise S-procedure).

    phi_i^2 <= (sum_j L_ij |z_j| + sum_k Lw_ik |w_k|)^2 <= m_i (sum_j L_ij^2 z_j^2 +
    sum_k Lw_ik^2 w_k^2) by Cauchy-Schwarz, m_i the number of non-zero entries of row i, so
    Dz = diag_j(sum_i tau_i m_i L_ij^2) and Dw = diag_k(sum_i tau_i m_i Lw_ik^2), built from
    the confirmed entries and the certificate's exact multipliers (lyap2's ``taus``).
    """
    Lz, Lw = dyn.rows
    p = P.nrows()
    condition = ck.cert.condition("lyap2")
    text = (condition.exact if condition else {}).get("taus")
    parts = [t.strip() for t in text.split(",")] if isinstance(text, str) else []
    if len(parts) != p:
        ck.require(
            "sector_multipliers",
            False,
            f"the certificate records {len(parts)} exact multipliers tau_i for {p} rows of phi",
        )
    taus = [_parse_fraction(t, "tau") for t in parts]
    negative = [i for i, t in enumerate(taus) if t < 0]
    ck.require(
        "sector_multipliers",
        not negative,
        f"{p} exact multipliers tau_i >= 0, one per row of phi (S-procedure)"
        if not negative
        else f"tau_{negative[0]} = {float(taus[negative[0]]):.6g} is negative",
    )
    weights = [sum(1 for v in Lz[i] + Lw[i] if v != 0) for i in range(p)]
    dz = [
        sum((taus[i] * weights[i] * Lz[i][j] ** 2 for i in range(p)), Fraction(0)) for j in range(p)
    ]
    top = top + _diagonal(dz)
    corner = _diagonal([-t for t in taus])
    q = 0 if dyn.vanishes else dyn.E.shape[1]
    if any(len(row) not in (0, q) for row in Lw):
        ck.require("sector_bound_w", False, f"Lw has columns for w but w has {q} components")
    if q == 0:
        return _block(top, P, P, corner), taus
    dw = [
        sum((taus[i] * weights[i] * Lw[i][k] ** 2 for i in range(p) if Lw[i]), Fraction(0))
        for k in range(q)
    ]
    PE = P * _flint(dyn.E)
    middle = _diagonal([v - gamma for v in dw])
    left = _block(top, PE, PE.transpose(), middle)
    column = fmpq_mat(
        [[P[i, j] for j in range(p)] for i in range(p)] + [[fmpq(0)] * p for _ in range(q)]
    )
    return _block(left, column, column.transpose(), corner), taus


def _diagonal(values: list[Fraction]) -> fmpq_mat:
    n = len(values)
    return fmpq_mat([[_fq(values[i]) if i == j else fmpq(0) for j in range(n)] for i in range(n)])


def _block(a: fmpq_mat, b: fmpq_mat, c: fmpq_mat, d: fmpq_mat) -> fmpq_mat:
    rows = []
    for i in range(a.nrows()):
        rows.append([a[i, j] for j in range(a.ncols())] + [b[i, j] for j in range(b.ncols())])
    for i in range(c.nrows()):
        rows.append([c[i, j] for j in range(c.ncols())] + [d[i, j] for j in range(d.ncols())])
    return fmpq_mat(rows)


# ---------------------------------------------------------------------------- bounds
@dataclass(frozen=True)
class _Claims:
    delta: Fraction
    a0: Fraction
    a1: Fraction
    a2: Fraction


def _check_bounds(ck: _Checker, model: SymbolicModel, dyn: _Dynamics) -> _Claims:
    from romsynth.verify.enclose import enclosing_interval, inf, sup_norm, sup_spectral_norm

    p = model.problem
    ws = p.certificate.workspace
    box = {
        s: (enclosing_interval(lo)[0], enclosing_interval(hi)[1])
        for s, lo, hi in zip(ws.symbols, ws.lower, ws.upper, strict=True)
    }
    cbar = ck.constant("cbar")
    rom_filter = _filter_of(p)
    region = (rom_filter.h, sp.Rational(cbar.numerator, cbar.denominator))
    budget = {"time_limit": VERIFY_TIME, "max_boxes": VERIFY_BOXES, "rel_tol": 1e-3}
    jacobians = [sp.ImmutableMatrix(J) for J in rom_filter.jacobian_forms]
    kappas = list(rom_filter.kappa_forms)

    def forms(items):
        return {"alternatives": list(items[1:])} if len(items) > 1 else {}

    def confirm(name: str, compute) -> Fraction:
        claim = ck.optional(name)
        if claim is None:
            return Fraction(0)
        result = compute(claim)  # stops as soon as the claim is confirmed (or violated)
        upper = None if result.upper is None else float(result.upper)
        lower = result.sampled
        if lower is not None and lower > float(claim) * (1 + 1e-12):
            ck.require(
                f"bound_{name}",
                False,
                f"the claimed {name} = {float(claim):.6g} is violated: the quantity "
                f"reaches {lower:.6g} at {result.witness}",
            )
        holds = result.upper is not None and result.upper <= claim
        ck.require(
            f"bound_{name}",
            holds,
            f"re-bounded: sup <= {upper:.6g} <= claimed {float(claim):.6g}"
            if holds
            else f"cannot confirm the claimed {name} = {float(claim):.6g}: the recomputed "
            f"sound bound is {'none' if upper is None else f'{upper:.6g}'}",
        )
        return claim

    delta = _confirm_delta(ck, model, box, region, budget, sup_norm, dyn, rom_filter)
    a0 = a1 = a2 = Fraction(0)
    if ck.optional("A0") is not None:
        drifts = [
            sp.ImmutableMatrix(J * (p.rom.drift + p.rom.actuation * k))
            for J, k in zip(jacobians, kappas, strict=True)
        ]
        a0 = confirm(
            "A0",
            lambda claim: sup_norm(
                drifts[0], box, region=region, target=claim, **forms(drifts), **budget
            ),
        )
    if ck.optional("A1") is not None:
        gains = [sp.ImmutableMatrix(J * p.rom.actuation) for J in jacobians]
        a1 = confirm(
            "A1",
            lambda claim: sup_spectral_norm(
                gains[0], box, region=region, target=claim, **forms(gains), **budget
            ),
        )
    if ck.optional("A2") is not None:
        a2 = confirm(
            "A2",
            lambda claim: sup_spectral_norm(
                jacobians[0], box, region=region, target=claim, **forms(jacobians), **budget
            ),
        )
    needs = {"jkd": (not dyn.vanishes, False), "rdot": (True, True), "rdot_and_rff": (True, True)}
    need_a2, need_a01 = needs[dyn.kind]
    missing = []
    if need_a01 and (ck.optional("A0") is None or ck.optional("A1") is None):
        missing.append("A0/A1")
    if need_a2 and delta > 0 and ck.optional("A2") is None:
        missing.append("A2")
    ck.require(
        "bounds_present",
        not missing,
        "every bound wbar needs is present" if not missing else f"missing bounds: {missing}",
    )
    separations = [
        sp.Max(s_, -b_) for s_, b_ in zip(rom_filter.s_forms, rom_filter.b_forms, strict=True)
    ]
    claim = ck.constant("issf_separation")  # a sound lower bound of the infimum, > 0
    separation = inf(
        separations[0],
        box,
        region=region,
        time_limit=VERIFY_TIME,
        max_boxes=20_000,  # the shared bounder's default: re-bounds are never coarser
        rel_tol=1e-3,
        target=claim,
        **forms(separations),
    )
    lower = separation.lower
    ok = claim > 0 and lower is not None and lower >= claim
    shown = None if lower is None else float(lower)
    ck.require(
        "issf",
        ok,
        f"inf over Y_cbar of max(||L_g h||^2, -b) >= {shown} >= claimed {float(claim):.6g} > 0"
        ": Y_cbar misses {a = 0, b >= 0}, so a . kappa > b strictly there"
        if ok
        else f"cannot confirm the claimed ISSf separation {float(claim):.6g} > 0 (verify's "
        f"rigorous lower bound of the infimum over Y_cbar: {shown}; sampled "
        f"{separation.sampled})",
        "constants[issf_separation]",
    )
    return _Claims(delta, a0, a1, a2)


def _confirm_delta(ck, model, box, region, budget, sup_norm, dyn, rom_filter) -> Fraction:
    claim = ck.optional("delta")
    if model.discrepancy.verdict.exact:
        ck.require(
            "bound_delta",
            claim == 0,
            "d = 0 proved symbolically (re-derived): delta = 0"
            if claim == 0
            else f"d = 0 is proved symbolically, so delta is 0, not {claim}",
            "constants[delta]",
        )
        return claim
    if claim is None:
        ck.require("bound_delta", False, "d is not zero but the certificate has no delta")
    p = model.problem
    on_y = {
        proj: s
        for s, proj in zip(p.rom.states, p.rom.state_projection, strict=True)
        if proj.is_Symbol
    }
    d = (
        model.discrepancy.closed_loop
        if model.discrepancy.closed_loop is not None
        else model.discrepancy.open_loop
    )
    d = sp.ImmutableMatrix(sp.Matrix(d).subs(on_y))
    if not d.free_symbols <= set(p.rom.states):
        return _confirm_delta_on_z(ck, model, box, region, budget, sup_norm, dyn, rom_filter)
    result = sup_norm(d, box, region=region, target=claim, **budget)
    holds = result.upper is not None and result.upper <= claim
    upper = None if result.upper is None else float(result.upper)
    ck.require(
        "bound_delta",
        holds,
        f"re-bounded: sup ||d|| <= {upper} <= claimed {float(claim):.6g}"
        if holds
        else f"cannot confirm delta = {float(claim):.6g} (sound bound {upper})",
    )
    return claim


def _confirm_delta_on_z(ck, model, box, region, budget, sup_norm, dyn, rom_filter) -> Fraction:
    """d reads FOM states outside pi(x): re-bound it over Y_cbar x {z'Pz <= beta_cap}.

    Rebuilt here from the problem: x = Phi(y, z, r) by linsolve of pi(x) = y, T(x, r) = z
    (the declared chart, re-checked invariant, substituted first), then r = kappa(y) and
    r_ff = J_kappa(y) (f(y) + g(y) psi(x)), each identical form of kappa (the filter's
    ``kappa_forms``/``jacobian_forms``) offered to the bounder. The set is the
    certificate's exact P at the recorded level beta_cap (the bounder's exact rational
    map of the unit ball covers it), and beta <= beta_cap is required, so Omega_beta lies in
    the set over which delta is confirmed.
    """
    p = model.problem
    claim = ck.optional("delta")
    z = [sp.Symbol(f"_z{i}", real=True) for i in range(len(dyn.names))]
    try:
        inverse = _local_inverse(ck, p, dyn.T, z)
    except (ValueError, TypeError) as exc:  # linsolve: no unique solution
        ck.require(
            "bound_delta",
            False,
            f"d depends on states outside pi(x) and x -> (pi(x), T(x, r)) cannot be inverted "
            f"({exc}): delta cannot be re-bounded over Omega_beta",
        )
    d = model.discrepancy.closed_loop
    if d is None:
        ck.require("bound_delta", False, "d depends on the input of a black-box interface")
    r = list(p.interface.reference)
    r_ff = list(p.interface.feedforward or ())
    psi = sp.Matrix(p.rom.control_projection).xreplace(inverse)
    d = sp.Matrix(d).xreplace(inverse)
    forms = []
    for kappa, J in zip(rom_filter.kappa_forms, rom_filter.jacobian_forms, strict=True):
        at = dict(zip(r, kappa, strict=True))
        form = d
        if r_ff:
            ff = sp.Matrix(J) * (
                sp.Matrix(p.rom.drift) + sp.Matrix(p.rom.actuation) * psi.xreplace(at)
            )
            form = form.xreplace(dict(zip(r_ff, ff, strict=True)))
        forms.append(sp.ImmutableMatrix(form.xreplace(at)))
    left = forms[0].free_symbols - set(p.rom.states) - set(z)
    if left:
        ck.require(
            "bound_delta",
            False,
            f"d(Phi(y, z, kappa(y))) still depends on {sorted(map(str, left))}: not re-boundable",
        )
    alternatives = {"alternatives": forms[1:]} if len(forms) > 1 else {}
    if not forms[0].free_symbols & set(z):  # the other states enter only through y
        result = sup_norm(forms[0], box, region=region, target=claim, **alternatives, **budget)
        where = "Y_cbar (d(Phi(y, z, kappa(y))) does not depend on z)"
    else:
        cap = ck.optional("beta_cap")
        if cap is None:
            ck.require(
                "bound_delta",
                False,
                "d depends on the error coordinates z but the certificate records no beta_cap "
                "(the level of {z'Pz <= beta_cap} over which delta was bounded)",
            )
        beta = ck.constant("beta")
        ck.require(
            "beta_within_cap",
            0 < cap and beta <= cap,
            f"beta = {float(beta):.6g} <= beta_cap = {float(cap):.6g} (exact): Omega_beta lies in "
            "Y_cbar x {z'Pz <= beta_cap}"
            if 0 < cap and beta <= cap
            else f"beta = {float(beta):.6g} exceeds beta_cap = {float(cap):.6g} (or beta_cap "
            "<= 0): delta was not bounded over all of Omega_beta",
        )
        P = _cert_matrix(ck, "P")
        try:
            result = sup_norm(
                forms[0],
                box,
                region=region,
                ellipsoid=(tuple(z), P, _rational(cap)),
                target=claim,
                **alternatives,
                **budget,
            )
        except ValueError as exc:  # P not exactly symmetric positive definite, no map
            ck.require("bound_delta", False, f"the ellipsoid z'Pz <= beta_cap is unusable: {exc}")
        where = f"Y_cbar x {{z'Pz <= beta_cap = {float(cap):.6g}}} (exact P, exact rational map)"
    if result.sampled is not None and result.sampled > float(claim) * (1 + 1e-12):
        ck.require(
            "bound_delta",
            False,
            f"the claimed delta = {float(claim):.6g} is violated: ||d|| reaches "
            f"{result.sampled:.6g} in {where} at {result.witness}",
        )
    holds = result.upper is not None and result.upper <= claim
    upper = None if result.upper is None else float(result.upper)
    ck.require(
        "bound_delta",
        holds,
        f"re-bounded over {where}: sup ||d|| <= {upper:.6g} <= claimed {float(claim):.6g}"
        if holds
        else f"cannot confirm delta = {float(claim):.6g} over {where} (sound bound {upper})",
    )
    return claim


# --------------------------------------------------------------------------- theorem
_SQRT2_UPPER = Fraction(1414214, 1000000)  # 1.414214^2 = 2.0000012... > 2
assert _SQRT2_UPPER * _SQRT2_UPPER > 2


def _sqrt_upper(value: Fraction) -> Fraction:
    """A rational >= sqrt(value), exact for perfect squares."""
    if value <= 0:
        return Fraction(0)
    num, den = value.numerator, value.denominator
    rn, rd = math.isqrt(num), math.isqrt(den)
    if rn * rn == num and rd * rd == den:
        return Fraction(rn, rd)
    scale = 10**30
    root = Fraction(math.isqrt(num * scale * scale // den) + 1, scale)
    while root * root < value:
        root += Fraction(1, scale)
    return root


def _claimed_bounds(ck: _Checker) -> _Claims:
    """The certificate's bound claims (confirmed later by verify's own evaluator)."""

    def claim(name: str) -> Fraction:
        value = ck.optional(name)
        return Fraction(0) if value is None else value

    return _Claims(claim("delta"), claim("A0"), claim("A1"), claim("A2"))


def _check_theorem(ck: _Checker, model: SymbolicModel, dyn: _Dynamics, bounds: _Claims) -> Fraction:
    """Definition 1 and Theorem 2 in exact rationals; iota, mu_max, alpha_max and c are
    rebuilt here and the certificate's must be the rebuilt ones. Returns the rebuilt c."""
    s = model.problem.safety
    shown: list[tuple] = []  # (condition, value, margin) rebuilt: compared after the proofs
    lam, gamma, rho = ck.constant("lambda"), ck.constant("gamma"), ck.constant("rho")
    beta, mu = ck.constant("beta"), ck.constant("mu")
    wbar, cbar = ck.constant("wbar"), ck.constant("cbar")
    alpha, eps = Fraction(str(s.alpha)), Fraction(str(s.epsilon))
    sigma = None if s.sigma is None else Fraction(str(s.sigma))
    if dyn.vanishes:
        u0 = u1 = Fraction(0)
    elif dyn.kind == "jkd":
        u0, u1 = bounds.a2 * bounds.delta, Fraction(0)
    else:
        # ||(rdot, r_ff)|| <= sqrt(2) max(||rdot||, ||r_ff||): any rational factor >= sqrt(2)
        scale = Fraction(1) if dyn.kind == "rdot" else _SQRT2_UPPER
        u0 = scale * (bounds.a0 + bounds.a2 * bounds.delta)
        u1 = scale * bounds.a1 / _sqrt_lower(rho)
    # wbar is the bound u0 + u1 sqrt(beta) itself (exact when beta is a rational square)
    low, high = u0 + u1 * _sqrt_lower(beta), u0 + u1 * _sqrt_upper(beta)
    ck.require(
        "wbar",
        low <= wbar <= high,
        f"wbar = {float(wbar):.6g} = u0 + u1 sqrt(beta) = {float(high):.6g}, rebuilt from the "
        "confirmed bounds"
        if low <= wbar <= high
        else f"wbar = {float(wbar):.6g} is not u0 + u1 sqrt(beta) = {float(high):.6g} rebuilt "
        "from the bounds" + (" (it is below: not a bound of ||w||)" if wbar < low else ""),
        "constants[wbar]",
    )
    iota = gamma * wbar * wbar
    _same(ck, "iota", iota, "gamma wbar^2")
    small_gain = math.sqrt(float(gamma) / float(lam)) * float(u1)
    ck.derived += [float(iota / lam), small_gain, float(u0), float(u1)]
    ck.require(
        "beta_fixed_point",
        beta * lam > iota,
        f"beta = {float(beta):.6g} > iota/lambda = {float(iota / lam):.6g}",
        "constants[beta]",
    )
    shown.append(("beta_fixed_point", beta, beta - iota / lam, "beta; margin beta - iota/lambda"))
    mu_max = 4 * rho * (lam - alpha) / eps
    gain = lam - alpha - eps * mu / (4 * rho)
    ck.require(
        "gain_condition",
        0 < mu <= mu_max and gain >= 0,
        f"0 < mu = {float(mu):.6g} <= mu_max = 4 rho (lambda - alpha)/eps = {float(mu_max):.6g}"
        f": lambda - alpha - eps mu/(4 rho) = {float(gain):.6g} >= 0",
        "constants[mu]",
    )
    shown.append(("gain_condition", lam, gain, "lambda; lambda - alpha - eps mu/(4 rho)"))
    if ck.cert.constant("alpha_max") is not None:
        _same(ck, "alpha_max", lam - eps * mu / (4 * rho), "lambda - eps mu / (4 rho)")
    c = iota / mu
    if sigma is not None:
        c += sigma * bounds.delta * bounds.delta / 4
    c /= alpha
    _same(ck, "c", c, "(sigma delta^2/4 + iota/mu)/alpha", key="inflation")
    ck.require(
        "region_closure", c <= cbar, f"c = {float(c):.6g} <= cbar = {float(cbar):.6g}",
        "constants[cbar]",
    )  # fmt: skip
    shown.append(("region_closure", c, cbar - c, "c; margin cbar - c"))
    for key, value in (("bound_delta", bounds.delta), ("bound_A0", bounds.a0)):
        shown.append((key, value, None))
    shown.append(("bound_A1", bounds.a1, None))
    shown.append(("bound_A2", bounds.a2, None))
    separation = ck.optional("issf_separation")
    shown.append(("issf", separation, separation))
    if ck.cert.condition("beta_within_cap") is not None:
        cap = ck.constant("beta_cap")
        ck.require(
            "beta_within_cap",
            0 < cap and beta <= cap,
            f"beta = {float(beta):.6g} <= beta_cap = {float(cap):.6g} (exact)",
            "constants[beta_cap]",
        )
        shown.append(("beta_within_cap", beta, cap - beta))
    for key, value, margin, *formula in shown:
        claims.compare_condition(ck, key, value, margin, *formula)
    return c


def _same(ck: _Checker, name: str, rebuilt: Fraction, formula: str, key: str = "") -> None:
    """The certificate's constant ``name`` is exactly the rebuilt value."""
    claimed = ck.constant(name)
    ck.require(
        key or name,
        claimed == rebuilt,
        f"{name} = {float(rebuilt):.6g} = {formula}, rebuilt exactly"
        if claimed == rebuilt
        else f"the certificate's {name} = {float(claimed):.6g} ({_text(claimed)}) is not "
        f"{formula} = {float(rebuilt):.6g} ({_text(rebuilt)}) rebuilt from the exact values",
        f"constants[{name}]",
    )


def _text(value: Fraction) -> str:
    text = f"{value.numerator}/{value.denominator}" if value.denominator != 1 else str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _sqrt_lower(value: Fraction) -> Fraction:
    upper = _sqrt_upper(value)
    return value / upper if upper else Fraction(0)


# ------------------------------------------------------------------------ start, domain
def _check_start(ck: _Checker, model: SymbolicModel, dyn: _Dynamics, P: fmpq_mat) -> None:
    from romsynth.verify.enclose import enclosing_interval, inf, sup

    p = model.problem
    if p.start.point is None:
        ck.require("start_in_W", False, "start boxes are not verified by this version")
    x0 = dict(zip(p.fom.states, p.start.point, strict=True))
    y0 = [enclosing_interval(e.subs(x0)) for e in p.rom.state_projection]
    ws = p.certificate.workspace
    inside = all(
        enclosing_interval(lo)[1] <= a and b <= enclosing_interval(hi)[0]
        for (a, b), lo, hi in zip(y0, ws.lower, ws.upper, strict=True)
    )
    rom_filter = _filter_of(p)
    r0 = dict(zip(p.interface.reference, rom_filter.kappa, strict=True))
    z0 = sp.Matrix([e.subs(x0).subs(r0) for e in dyn.T])
    P_sym = sp.Matrix(
        [
            [sp.Rational(int(P[i, j].p), int(P[i, j].q)) for j in range(P.ncols())]
            for i in range(P.nrows())
        ]
    )
    V0 = (z0.T * P_sym * z0)[0, 0]
    box = dict(zip(p.rom.states, y0, strict=True))
    v_up = sup(V0, box, time_limit=4.0).upper
    h_low = inf(rom_filter.h, box, time_limit=4.0).lower
    if ck.cert.route == "sos":
        V0 = (
            _cert_polynomial(ck, dyn.symbols)
            .as_expr()
            .subs(dict(zip(dyn.symbols, z0, strict=True)), simultaneous=True)
        )
        v_up = sup(V0, box, time_limit=4.0).upper
    if v_up is None or h_low is None:
        ck.require("start_in_W", False, "V(x0) or h(pi(x0)) could not be enclosed")
    beta, mu, c = ck.constant("beta"), ck.constant("mu"), ck.constant("c")
    margin = Fraction(h_low) - Fraction(v_up) / mu + c
    ok = inside and Fraction(v_up) <= beta and margin >= 0
    ck.record(
        "start_in_W",
        ok,
        f"pi(x0) in Y: {inside}; V(x0) <= {float(v_up):.6g} (beta = {float(beta):.6g}); "
        f"B(x0) + c >= {float(margin):.6g}",
    )
    _check_start_record(ck, Fraction(h_low), Fraction(v_up))


#: The start's enclosures shown must agree with verify's own to this relative tolerance
#: (both are rigorous enclosures of one number at one point; they differ by rounding).
START_REL_TOL = Fraction(1, 10**9)


def _check_start_record(ck: _Checker, h_low: Fraction, v_up: Fraction) -> None:
    """The start's numbers shown are verify's: h(pi(x0)) and V(x0) to START_REL_TOL, and
    B(x0) + c and the margin exactly the formula of those two."""
    condition = ck.cert.condition("start_in_W")
    if condition is None or "h0_lower" not in condition.exact:
        ck.require("start_in_W", False, "the certificate does not show h(pi(x0)) and V(x0)",
                   "conditions[start_in_W].exact")  # fmt: skip
    shown = {k: _parse_fraction(condition.exact.get(k), k) for k in ("h0_lower", "V0_upper")}
    for name, mine in (("h0_lower", h_low), ("V0_upper", v_up)):
        close = abs(shown[name] - mine) <= START_REL_TOL * (1 + abs(mine))
        ck.require(
            f"start_{name}",
            close,
            f"{name} = {float(shown[name]):.9g} is verify's own enclosure {float(mine):.9g}"
            if close
            else f"{name} = {float(shown[name]):.9g} shown, but verify encloses it at "
            f"{float(mine):.9g} (h(pi(x0)); V(x0) = z0' P z0 with the certificate's P)",
            f"conditions[start_in_W].exact.{name}",
        )
    beta, mu, c = ck.constant("beta"), ck.constant("mu"), ck.constant("c")
    value = shown["h0_lower"] - shown["V0_upper"] / mu + c
    claims.compare_condition(ck, "start_in_W", value, min(value, beta - shown["V0_upper"]))


def _check_domain(ck: _Checker, dyn: _Dynamics, P: fmpq_mat) -> None:
    if all(b is None for b in dyn.bounds):
        ck.record("omega_in_domain", True, "no coordinate bounds declared: D is the whole space")
        return
    Pinv = P.inv()
    beta = _fq(ck.constant("beta"))
    cap = ck.optional("beta_cap")
    if cap is not None:  # the half-widths of the box around {z'Pz <= beta_cap} (prose)
        ck.derived += [math.sqrt(float(cap) * float(Pinv[i, i])) for i in range(P.nrows())]
    worst = []
    for i, bound in enumerate(dyn.bounds):
        if bound is None:
            continue
        reach = beta * Pinv[i, i] / _fq(Fraction(str(bound)) ** 2)
        worst.append((Fraction(int(reach.p), int(reach.q)), dyn.names[i]))
    ratio, name = max(worst)
    ck.record(
        "omega_in_domain",
        ratio <= 1,
        f"max_i beta (P^-1)_ii / bound_i^2 = {float(ratio):.6g} <= 1 (coordinate {name}), exact",
    )
    claims.compare_condition(ck, "omega_in_domain", ratio, None)
    if dyn.w_bound is not None:
        wbar = ck.constant("wbar")
        ck.require(
            "w_in_box",
            wbar <= dyn.w_bound,
            f"wbar = {float(wbar):.6g} <= w_bound = {float(dyn.w_bound):.6g} (the box of L, L_w)",
        )
        claims.compare_condition(ck, "w_in_box", wbar, dyn.w_bound - wbar)

"""The SOS route: a polynomial simulation function V(z) (docs/method.md, section 3).

Error dynamics zdot = f(z) + E w, f polynomial with rational coefficients and f(0) = 0, E a
constant rational p x q matrix (q = 0: no w), tracking error C z, optional box domain
D = {|z_i| <= b_i}. The unknown V has all monomials of degree 2..2d. For a trial decay
lambda (a cvxpy Parameter: a sweep re-solves without recompiling) solve

    lyap1:  V(z) - z'P_low z  SOS (globally),   P_low - rho C'C >= eta I,   rho = 1,
    lyap2:  -grad V(z) . (f(z) + E w) - lambda V(z) + gamma ||w||^2
              - sum_i s_i(z, w) (b_i^2 - z_i^2)   SOS in (z, w),  s_i SOS,
    minimise gamma   (q = 0: minimise lambda_max of the Gram matrix of V, the analogue of
                      lmi.py's max lambda_min(P^-1), i.e. the smallest V),

so that V >= z'P_low z >= rho ||C z||^2 everywhere ({V <= beta} lies in the ellipsoid
{z'P_low z <= beta}, which the quadratic machinery of the later stages reuses), and on D,
Vdot <= -lambda V + gamma ||w||^2, i.e. iota = gamma wbar^2 (Definition 1). The multipliers
s_i are used only when a domain is given; they have degree 2 ceil(deg/2) - 2 and no constant
term (lyap2 vanishes at 0, so s_i(0) = 0 is forced). Their basis has monomials in z only
unless 2d - 1 > deg f (e.g. a quartic V on linear dynamics): then b(z)'w = -(E' grad V)'w
outgrows a(z) at large |z| and the w^2 coefficient must grow outside the box, so the basis
also gets monomials with one w factor (s_i(z, w), quadratic in w; a larger program).

Every Gram matrix carries an interior margin eta. Solver answers are advice:
:func:`check_solution` re-derives both polynomials exactly from the rounded rational V,
P_low, gamma (rounded up) and multipliers, and proves each Gram matrix PSD exactly
(:mod:`romsynth.sos.check`); only then is the condition labelled ``sdp+check``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

from romsynth.core import exact
from romsynth.sos.basis import monomials
from romsynth.sos.check import (
    NUMERICAL,
    SDP_CHECK,
    GramProof,
    check_gram,
    exact_gram,
    gram_polynomial,
)
from romsynth.sos.polynomials import LinearPolynomial, Monomial, RationalPolynomial, sum_linear
from romsynth.sos.program import (
    SosProgram,
    SosSolution,
    symmetric_box_constraints,
)

__all__ = ["SosAnswer", "SosCheck", "SosSimulationProgram", "check_solution"]

ROUND_BITS = 48


@dataclass(frozen=True)
class SosAnswer:
    """One solve at a fixed lambda (mirrors :class:`romsynth.routes.lmi.LmiAnswer`).

    ``status`` is the solver's own word (advice only). ``V`` holds the coefficients of the
    monomials ``V_basis`` (in z), ``P`` is P_low, ``solution`` every block and Gram matrix.
    """

    decay: float
    gamma: float | None
    P: np.ndarray | None
    V: np.ndarray | None
    V_basis: tuple[Monomial, ...]
    solver: str
    status: str
    seconds: float
    solution: SosSolution | None = None
    attempts: tuple[str, ...] = ()  # every backend tried, in order, with its outcome

    @property
    def found(self) -> bool:
        return self.P is not None and self.gamma is not None and self.V is not None

    def gram(self, name: str) -> tuple[tuple[Monomial, ...], np.ndarray]:
        """(basis, float Gram matrix) of ``lyap1``, ``lyap2`` or a multiplier ``s_<i>``."""
        return self.solution.grams[name].basis, self.solution.gram(name)


@dataclass(frozen=True)
class SosCheck:
    """The exact a posteriori check of an answer (mirrors ``LmiCheck``).

    ``V`` and ``P`` (= P_low) are the exact rationals that were checked; ``gamma`` is rounded
    up from the solver's value. ``lyap1`` proves V - z'Pz = m'Gm with G PSD, ``lyap1_matrix``
    proves P - rho C'C >= margin I, ``lyap2`` proves the decay polynomial SOS with the
    multipliers ``multipliers[i]`` (each an exact PSD Gram, s_i = m'Gm) for the coordinates
    ``bounded``.
    """

    decay: Fraction
    gamma: Fraction
    rho: Fraction
    P: exact.RationalMatrix
    V: sp.Expr
    lyap1: GramProof
    lyap1_matrix: exact.DefinitenessProof
    lyap2: GramProof
    multipliers: tuple[GramProof, ...]
    bounded: tuple[int, ...]
    domain: tuple[Fraction | None, ...] | None

    @property
    def holds(self) -> bool:
        return (
            self.lyap1.holds
            and self.lyap1_matrix.holds
            and self.lyap2.holds
            and all(m.holds for m in self.multipliers)
        )

    @property
    def label(self) -> str:
        return SDP_CHECK if self.holds else NUMERICAL


# ---------------------------------------------------------------------------------------
# data


@dataclass(frozen=True)
class _Data:
    z: tuple[sp.Symbol, ...]
    f: tuple[RationalPolynomial, ...]
    E: exact.RationalMatrix
    C: exact.RationalMatrix
    q: int
    bounds: tuple[Fraction | None, ...] | None


def _matrix(M: object, rows: int | None, name: str) -> exact.RationalMatrix:
    """An exact rational matrix with ``rows`` rows (possibly no columns; None: any)."""
    if M is None:
        return [[] for _ in range(rows)]
    if isinstance(M, sp.MatrixBase):
        shape = M.shape
        entries = [[M[i, j] for j in range(shape[1])] for i in range(shape[0])]
    else:
        arr = np.asarray(M, dtype=object)
        if arr.size == 0:
            return [[] for _ in range(rows or 0)]
        if arr.ndim != 2:
            raise ValueError(f"{name} must be a matrix, got shape {arr.shape}")
        entries = arr.tolist()
    if rows is not None and len(entries) != rows:
        raise ValueError(f"{name} has {len(entries)} rows, expected {rows}")
    return [[exact.to_fraction(v) for v in row] for row in entries]


def _data(f, E, C, z_symbols, bounds) -> _Data:
    z = tuple(z_symbols)
    n = len(z)
    if len(f) != n:
        raise ValueError(f"f has {len(f)} components for {n} states")
    fs = tuple(RationalPolynomial.from_sympy(fi, z) for fi in f)
    for k, fk in enumerate(fs):
        if fk.coefficient((0,) * n) != 0:
            raise ValueError(f"f({z}) must vanish at z = 0; component {k} does not")
    E_ = _matrix(E, n, "E")
    q = len(E_[0]) if E_ and E_[0] else 0
    C_ = _matrix(C, None, "C")
    if C_ and len(C_[0]) != n:
        raise ValueError(f"C has {len(C_[0])} columns for {n} states")
    if bounds is not None:
        if len(bounds) != n:
            raise ValueError(f"bounds has {len(bounds)} entries for {n} states")
        bounds = tuple(None if b is None else exact.to_fraction(b) for b in bounds)
        if any(b is not None and b <= 0 for b in bounds):
            raise ValueError("every bound must be positive")
        if all(b is None for b in bounds):
            bounds = None
    return _Data(z, fs, E_, C_, q, bounds)


def _inputs(data: _Data, zw: tuple[sp.Symbol, ...]) -> list[RationalPolynomial]:
    """f_k(z) + sum_j E_kj w_j over (z, w)."""
    n = len(data.z)
    out = []
    for k in range(n):
        poly = data.f[k].lift(zw)
        for j in range(data.q):
            poly = poly + RationalPolynomial.variable(zw, n + j).scale(data.E[k][j])
        out.append(poly)
    return out


def _multiplier_degree(degree: int) -> int:
    return 2 * math.ceil(degree / 2) - 2


def _needs_w_multipliers(data: _Data, degree: int) -> bool:
    """Whether the multipliers should depend on w (the default rule).

    lyap2 is a(z) + b(z)'w + gamma ||w||^2 with b = E' grad V of degree 2d - 1 and a of degree
    2d - 1 + deg f. Globally, b(z)'w can only be dominated when deg b^2 <= deg a, i.e.
    2d - 1 <= deg f; otherwise the w^2 coefficient must grow with z outside the box, which
    needs multipliers with w^2 terms (a larger program).
    """
    deg_f = max((fk.degree for fk in data.f), default=1)
    return data.q > 0 and data.bounds is not None and degree - 1 > deg_f


def _multiplier_basis(n: int, q: int, degree: int, in_w: bool) -> tuple[Monomial, ...]:
    """(z, w) monomials of degree 1..degree/2 with at most one w factor (none unless
    ``in_w``)."""
    top = 1 if in_w else 0
    return tuple(m for m in monomials(n + q, 1, degree // 2) if sum(m[n:]) <= top)


# ---------------------------------------------------------------------------------------
# the program


class SosSimulationProgram:
    """The program above, compiled once per backend; :meth:`solve` re-solves at a new lambda.

    Parameters
    ----------
    f
        The n components of the drift (sympy, polynomial in ``z_symbols``, rational).
    E, C
        Constant rational matrices (n x q, q may be 0; k x n).
    z_symbols
        The error coordinates.
    degree
        The even degree 2d of V (2: V quadratic, the bounded-real LMI in SOS form).
    bounds
        Optional b_i > 0 (None entries: unbounded coordinate) for the domain |z_i| <= b_i.
    solver
        ``auto`` (by size: clarabel for small programs, SCS for large), ``clarabel`` or
        ``scs``; the other one is the fallback.
    margin
        The interior margin eta of every Gram matrix and of P_low - rho C'C (None: per
        backend, :data:`romsynth.sos.program.DEFAULT_MARGINS`).
    """

    def __init__(
        self,
        f: Sequence[object],
        E: object,
        C: object,
        z_symbols: Sequence[sp.Symbol],
        degree: int,
        bounds: Sequence[object | None] | None = None,
        solver: str = "auto",
        margin: float | None = None,
        multipliers_in_w: bool | None = None,
    ):
        if degree < 2 or degree % 2:
            raise ValueError(f"the degree of V must be even and >= 2, got {degree}")
        self.data = _data(f, E, C, z_symbols, bounds)
        self.exact_data = (f, E, C, tuple(z_symbols), bounds)
        self.degree = degree
        self.margin = margin
        if multipliers_in_w is None:
            multipliers_in_w = _needs_w_multipliers(self.data, degree)
        self.multipliers_in_w = multipliers_in_w
        self.with_disturbance = self.data.q > 0
        self.program = SosProgram(margin)
        self.decay = self.program.parameter("decay", nonneg=True)
        self._build()
        self.solver_names = self.program.solver_order(solver)

    def _build(self) -> None:
        d, prog = self.data, self.program
        z, n, q = d.z, len(d.z), d.q
        self.w = tuple(sp.Dummy(f"w{j}") for j in range(q))
        zw = z + self.w
        self.V_basis = monomials(n, 2, self.degree)
        V = prog.polynomial("V", z, self.V_basis)
        P = prog.symmetric("P", n)
        spec1 = prog.add_sos("lyap1", V - SosProgram.quadratic_form("P", z, n))
        CtC = np.array([[float(v) for v in row] for row in exact.matmul(exact.transpose(d.C), d.C)])
        prog.add_constraint(P - CtC >> prog.eta * np.eye(n))
        Vl = V.lift(zw)
        flow = _inputs(d, zw)
        p2 = -sum_linear((Vl.diff(k).times(flow[k]) for k in range(n)), zw)
        p2 = p2 - Vl.times_parameter("decay")
        if q:
            self.gamma = prog.variable("gamma", 1, nonneg=True)
            ww = RationalPolynomial(zw)
            for j in range(q):
                wj = RationalPolynomial.variable(zw, n + j)
                ww = ww + wj * wj
            p2 = p2 + LinearPolynomial.scalar(zw, "gamma", ww)
        self.bounded = ()
        if d.bounds is not None:
            ds = _multiplier_degree(p2.degree)
            if ds >= 2:
                self.bounded = tuple(k for k, b in enumerate(d.bounds) if b is not None)
                g = symmetric_box_constraints(z, d.bounds)
                basis = _multiplier_basis(n, q, ds, self.multipliers_in_w)
                terms = []
                for k, gk in zip(self.bounded, g, strict=True):
                    s = prog.sos_polynomial(f"s_{k}", zw, basis)
                    terms.append(s.times(gk.lift(zw)))
                p2 = p2 - sum_linear(terms, zw)
        prog.add_sos("lyap2", p2)
        if q:
            prog.minimize(self.gamma[0])
        else:
            prog.minimize(self._size_of_V(spec1, P))

    def _size_of_V(self, spec1, P):
        """lambda_max(G1 + T'P_low T): the Gram matrix of V = m'G1m + z'P_low z."""
        import cvxpy as cp

        n = len(self.data.z)
        index = {m: k for k, m in enumerate(spec1.basis)}
        T = np.zeros((n, spec1.size))
        for k in range(n):
            e = tuple(int(i == k) for i in range(n))
            if e in index:
                T[k, index[e]] = 1.0
        G = self.program.gram_variable("lyap1") + T.T @ P @ T
        return cp.lambda_max((G + G.T) / 2)

    # -- solving -----------------------------------------------------------------------
    def solve(self, decay: float) -> SosAnswer:
        """Solve at ``decay``: the configured backend, then the fallback when it fails."""
        attempts: list[str] = []
        answer = None
        for name in self.solver_names:
            answer = self._solve_with(decay, name)
            attempts.append(f"{name}: {answer.status}")  # timings: the sweep record only
            if answer.found or answer.status == "infeasible":
                break
        return dataclasses.replace(answer, attempts=tuple(attempts))

    def _solve_with(self, decay: float, name: str) -> SosAnswer:
        self.decay.value = float(decay)
        sol = self.program.solve(name)
        if not sol.found:
            return SosAnswer(
                decay, None, None, None, self.V_basis, name, sol.status, sol.seconds, sol
            )
        gamma = float(sol.values["gamma"][0]) if self.with_disturbance else 0.0
        n = len(self.data.z)
        P = sol.values["P"].reshape((n, n), order="F")
        V = np.asarray(sol.values["V"])
        return SosAnswer(
            decay, gamma, (P + P.T) / 2, V, self.V_basis, name, sol.status, sol.seconds, sol
        )

    def solve_checked(self, decay: float) -> tuple[SosAnswer, SosCheck | None]:
        """Solve, then check exactly; when an answer fails the check, try the other backend.
        Returns the first answer that passes, or the last answer with its failed check (None
        when no backend answered). ``answer.attempts`` lists every backend tried."""
        answer, check = None, None
        attempts: list[str] = []
        for name in self.solver_names:
            answer = self._solve_with(decay, name)
            note = f"{name}: {answer.status}"  # timings: the sweep record only
            if not answer.found:
                attempts.append(note)
                if answer.status == "infeasible":
                    check = None
                    break
                continue
            check = check_solution(answer, *self.exact_data)
            attempts.append(f"{note}, exact check {check.label}")
            if check.holds:
                break
        return dataclasses.replace(answer, attempts=tuple(attempts)), check


# ---------------------------------------------------------------------------------------
# the exact check


def _round(values: np.ndarray, up: bool = False) -> list[Fraction]:
    """Rationals on a grid 2^-48 relative to the largest |value| (rounded up if asked)."""
    values = np.asarray(values, dtype=float).ravel()
    top = float(np.max(np.abs(values))) if values.size else 0.0
    shift = math.floor(math.log2(top)) if top > 0 else 0
    D = 2 ** max(ROUND_BITS - shift, 1)
    if up:
        return [Fraction(math.ceil(v * D), D) for v in values]
    return [Fraction(round(v * D), D) for v in values]


def check_solution(
    answer: SosAnswer,
    f: Sequence[object],
    E: object,
    C: object,
    z_symbols: Sequence[sp.Symbol],
    bounds: Sequence[object | None] | None = None,
    gamma_slack: float = 1e-9,
) -> SosCheck:
    """Re-derive lyap1 and lyap2 exactly from the answer's rounded rationals; prove each
    Gram matrix (and each multiplier's) PSD exactly (module docstring).

    Only the problem data and the answer's numbers are used (no cvxpy object): V, P_low and
    the multiplier Gram matrices are rounded to rationals, gamma is rounded *up* by
    ``gamma_slack`` (relative), lambda is the exact rational of the float tried.
    """
    if not answer.found:
        raise ValueError("no answer to check")
    d = _data(f, E, C, z_symbols, bounds)
    z, n, q = d.z, len(d.z), d.q
    lam = exact.to_fraction(float(answer.decay))
    rho = Fraction(1)
    V = RationalPolynomial.from_dict(z, dict(zip(answer.V_basis, _round(answer.V), strict=True)))
    Pflat = _round(answer.P)
    P = exact.symmetrize([Pflat[i * n : (i + 1) * n] for i in range(n)])
    gamma = _round(np.array([answer.gamma * (1 + gamma_slack)]), up=True)[0] if q else Fraction(0)
    # lyap1: V - z'Pz SOS, P - rho C'C >= margin I
    zPz = RationalPolynomial.from_dict(z, _quadratic_terms(P, n))
    basis1, Q1 = answer.gram("lyap1")
    lyap1 = check_gram(V - zPz, basis1, Q1)
    CtC = exact.matmul(exact.transpose(d.C), d.C) if d.C else [[Fraction(0)] * n] * n
    lyap1_matrix = exact.prove_positive_semidefinite_with_margin(
        exact.add(P, exact.scale(-rho, CtC))
    )
    lyap2, multipliers, bounded = _check_decay(answer, d, V, lam, gamma)
    return SosCheck(
        lam,
        gamma,
        rho,
        P,
        V.to_sympy(),
        lyap1,
        lyap1_matrix,
        lyap2,
        tuple(multipliers),
        tuple(bounded),
        d.bounds,
    )


def _check_decay(answer: SosAnswer, d, V, lam: Fraction, gamma: Fraction):
    """lyap2 exactly: -dV/dz (f + E w) - lambda V + gamma ||w||^2 - sum_k s_k (b_k^2 - z_k^2)
    is SOS with each multiplier s_k SOS: (lyap2 check, multiplier checks, bounded k)."""
    z, n, q = d.z, len(d.z), d.q
    spec2 = answer.solution.grams["lyap2"]
    zw = spec2.variables
    if len(zw) != n + q or zw[:n] != z:
        raise ValueError("the answer's lyap2 variables do not match z and w")
    Vl = V.lift(zw)
    flow = _inputs(d, zw)
    p2 = RationalPolynomial(zw)
    for k in range(n):
        p2 = p2 - Vl.diff(k) * flow[k]
    p2 = p2 - Vl.scale(lam)
    for j in range(q):
        wj = RationalPolynomial.variable(zw, n + j)
        p2 = p2 + (wj * wj).scale(gamma)
    multipliers, bounded = [], []
    names = sorted(
        (s for s in answer.solution.grams if s.startswith("s_")), key=lambda s: int(s[2:])
    )
    for name in names:
        k = int(name[2:])
        if d.bounds is None or d.bounds[k] is None:
            raise ValueError(f"the answer has a multiplier for the unbounded coordinate {k}")
        basis, S = answer.gram(name)
        s = gram_polynomial(zw, basis, exact_gram(S))
        multipliers.append(check_gram(s, basis, S))
        bounded.append(k)
        zk = RationalPolynomial.variable(zw, k)
        g = RationalPolynomial.constant(zw, d.bounds[k] ** 2) - zk * zk
        p2 = p2 - s * g
    basis2, Q2 = answer.gram("lyap2")
    return check_gram(p2, basis2, Q2), multipliers, bounded


def _quadratic_terms(P: exact.RationalMatrix, n: int) -> Mapping[Monomial, Fraction]:
    out: dict[Monomial, Fraction] = {}
    for i in range(n):
        for j in range(n):
            m = [0] * n
            m[i] += 1
            m[j] += 1
            out[tuple(m)] = out.get(tuple(m), Fraction(0)) + P[i][j]
    return out

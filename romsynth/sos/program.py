"""SOS programs on cvxpy: Gram matrices, coefficient matching, S-procedure multipliers.

A condition "p is SOS" with p affine in decision variables x (and possibly one scalar
parameter factor, as in lambda V) becomes

    p(z; x) = m(z)' Q m(z),   Q >= eta I,

one linear equality per monomial (coefficient matching), written as a single sparse
constraint ``sum_blocks M_b x_b + sum_(param, b) param * (M_pb x_b) - L vec(Q) = 0``. The
small interior margin eta keeps the answer off the boundary of the cone, so that the exact
check (:mod:`romsynth.sos.check`) has room: solver residuals r must satisfy
N r <= lambda_min(Q) for Löfberg's test, and the Peyrl-Parrilo projection moves Q by about
r. eta is a cvxpy Parameter set per backend (:data:`DEFAULT_MARGINS`: SCS's answers are
accurate to ~1e-6 only, so it gets a larger margin, at some cost in optimality).

Domains enter through the S-procedure (Putinar): to prove p >= 0 where g_j(z) >= 0, prove
p - sum_j s_j g_j SOS with SOS multipliers s_j = m_j' S_j m_j, S_j >= eta I. Boxes give
g_i = b_i^2 - z_i^2 (symmetric) or (hi_i - z_i)(z_i - lo_i); ellipsoids g = beta - z'Pz.

The cvxpy problem is built once per backend (cvxpy's compiled-program cache is keyed by the
solver, so each backend keeps its own Problem over the same constraints); changing a
Parameter's value and re-solving reuses the compiled program (DPP: parameters only multiply
affine expressions). Backends: clarabel (interior point: accurate; its time grows like the
cube of the largest Gram block's N(N+1)/2) and SCS (first order: cheap iterations but slow,
inaccurate convergence on these programs, so iterations are capped and the margin is
larger), chosen by size and used as each other's fallback. Solver statuses are advice only.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import scipy.sparse as sparse
import sympy as sp

from romsynth.sos.basis import monomials, newton_basis
from romsynth.sos.polynomials import (
    ONE,
    LinearPolynomial,
    Monomial,
    RationalPolynomial,
    sum_linear,
)

__all__ = [
    "DEFAULT_MARGIN",
    "DEFAULT_MARGINS",
    "SOLVER_OPTIONS",
    "CLARABEL_MAX_SIZE",
    "GramSpec",
    "SosSolution",
    "SosProgram",
    "box_constraints",
    "symmetric_box_constraints",
    "ellipsoid_constraint",
    "multiplier_basis",
]

DEFAULT_MARGIN = 1e-6
# The interior margin per backend. Measured on the SOS route (n = 2 and 4, quartic V): with
# eta = 1e-6 SCS's answers fail the exact check (residuals ~1e-6 exceed the margin); with
# eta = 1e-4 they pass, gamma being ~1-10 % above clarabel's.
DEFAULT_MARGINS = {"CLARABEL": DEFAULT_MARGIN, "SCS": 1e-4}
# SCS runs to its iteration limit on points it cannot solve (and converges slowly on SOS
# programs): capped so that sweeps stay fast.
SOLVER_OPTIONS: dict[str, dict[str, object]] = {
    "CLARABEL": {},
    "SCS": {"max_iters": 5000, "eps_abs": 1e-6, "eps_rel": 1e-6},
}
# Above this many scalar Gram unknowns (sum of N(N+1)/2) "auto" starts with SCS. clarabel's
# time grows like the cube of the largest Gram block's N(N+1)/2 (measured: 1155 unknowns,
# largest N = 35, 1.2 s; largest N = 49, 5 s).
CLARABEL_MAX_SIZE = 4000


@dataclass(frozen=True)
class GramSpec:
    """A Gram matrix of the program: its name, variables, basis and role.

    ``kind`` is ``"condition"`` (p = m'Qm for a given p) or ``"multiplier"`` (a free SOS
    polynomial s = m'Sm used in the S-procedure). ``margin`` is a fixed eta, or None for the
    program's per-backend margin parameter.
    """

    name: str
    variables: tuple[sp.Symbol, ...]
    basis: tuple[Monomial, ...]
    kind: str
    margin: float | None

    @property
    def size(self) -> int:
        return len(self.basis)


@dataclass(frozen=True)
class SosSolution:
    """One solve: the solver's values of every block (None when it gave none).

    ``values[name]`` is a 1-d array for a vector block; ``gram(name)`` the N x N matrix.
    """

    solver: str
    status: str
    seconds: float
    objective: float | None
    values: Mapping[str, np.ndarray] | None
    grams: Mapping[str, GramSpec]

    @property
    def found(self) -> bool:
        return self.values is not None

    def gram(self, name: str) -> np.ndarray:
        n = self.grams[name].size
        return np.asarray(self.values[_gram_block(name)]).reshape((n, n), order="F")


def _gram_block(name: str) -> str:
    return f"gram:{name}"


class SosProgram:
    """An SOS program built incrementally, then compiled once per backend.

    Parameters
    ----------
    margin
        The interior margin eta of Gram matrices (Q >= eta I) for every backend; None: the
        per-backend :data:`DEFAULT_MARGINS`. It is the Parameter :attr:`eta`.
    """

    def __init__(self, margin: float | None = None):
        import cvxpy as cp

        self._cp = cp
        self.margins = (
            dict(DEFAULT_MARGINS) if margin is None else dict.fromkeys(DEFAULT_MARGINS, margin)
        )
        self.eta = cp.Parameter(nonneg=True, name="margin", value=DEFAULT_MARGIN)
        self._blocks: dict[str, object] = {ONE: np.ones(1)}
        self._sizes: dict[str, int] = {ONE: 1}
        self._parameters: dict[str, object] = {}
        self._grams: dict[str, GramSpec] = {}
        self._gram_vars: dict[str, object] = {}
        self._constraints: list = []
        self._objective = None
        self._problems: dict[str, object] = {}
        self.builds = 0  # how many cvxpy Problems were constructed (one per backend used)

    # -- decision variables ------------------------------------------------------------
    def _register(self, name: str, expr: object, size: int) -> None:
        if name in self._sizes:
            raise ValueError(f"block {name!r} already exists")
        if self._problems:
            raise RuntimeError("the program is already compiled; build it completely first")
        self._blocks[name] = expr
        self._sizes[name] = size

    def variable(self, name: str, size: int = 1, nonneg: bool = False):
        """A vector decision variable (a block); scalars have size 1 (use ``x[0]``)."""
        x = self._cp.Variable(size, name=name, nonneg=nonneg)
        self._register(name, x, size)
        return x

    def symmetric(self, name: str, n: int):
        """A symmetric n x n matrix variable; its block is vec(X) (column-major)."""
        X = self._cp.Variable((n, n), symmetric=True, name=name)
        self._register(name, self._cp.vec(X, order="F"), n * n)
        return X

    def parameter(self, name: str, value: float | None = None, nonneg: bool = True):
        """A scalar cvxpy Parameter that may multiply decision polynomials."""
        if name in self._parameters:
            raise ValueError(f"parameter {name!r} already exists")
        p = self._cp.Parameter(nonneg=nonneg, name=name)
        if value is not None:
            p.value = value
        self._parameters[name] = p
        return p

    def polynomial(
        self, name: str, variables: Sequence[sp.Symbol], basis: Sequence[Monomial]
    ) -> LinearPolynomial:
        """A decision polynomial sum_k c_k z^(basis_k) with free coefficients c (block)."""
        self.variable(name, len(basis))
        return LinearPolynomial.from_block(variables, name, basis)

    @staticmethod
    def quadratic_form(
        name: str, variables: Sequence[sp.Symbol], n: int, positions: Sequence[int] | None = None
    ) -> LinearPolynomial:
        """z'Xz for the symmetric block ``name`` (from :meth:`symmetric`), z the variables at
        ``positions`` (default: the first n)."""
        positions = list(positions) if positions is not None else list(range(n))
        size = len(variables)
        parts: dict[Monomial, dict[int, Fraction]] = {}
        for a in range(n):
            for b in range(n):
                m = [0] * size
                m[positions[a]] += 1
                m[positions[b]] += 1
                row = parts.setdefault(tuple(m), {})
                k = a + b * n
                row[k] = row.get(k, Fraction(0)) + 1
        return LinearPolynomial(tuple(variables), {(None, name): parts})

    def _new_gram(self, spec: GramSpec, psd: bool = True) -> LinearPolynomial:
        if spec.name in self._grams:
            raise ValueError(f"Gram matrix {spec.name!r} already exists")
        n = spec.size
        Q = self._cp.Variable((n, n), symmetric=True, name=_gram_block(spec.name))
        self._register(_gram_block(spec.name), self._cp.vec(Q, order="F"), n * n)
        self._grams[spec.name] = spec
        self._gram_vars[spec.name] = Q
        if psd and n:
            eta = self.eta if spec.margin is None else spec.margin
            self._constraints.append(Q >> eta * np.eye(n))
        return LinearPolynomial.gram(spec.variables, _gram_block(spec.name), spec.basis)

    def gram_variable(self, name: str):
        """The cvxpy matrix variable of a Gram matrix (for extra constraints/objectives)."""
        return self._gram_vars[name]

    # -- conditions --------------------------------------------------------------------
    def sos_polynomial(
        self,
        name: str,
        variables: Sequence[sp.Symbol],
        basis: Sequence[Monomial],
        margin: float | None = None,
    ) -> LinearPolynomial:
        """A free SOS polynomial s = m'Sm, S >= margin I (an S-procedure multiplier; margin
        None: the program's eta)."""
        spec = GramSpec(name, tuple(variables), tuple(basis), "multiplier", margin)
        return self._new_gram(spec)

    def add_sos(
        self,
        name: str,
        poly: LinearPolynomial | RationalPolynomial,
        basis: Sequence[Monomial] | None = None,
        margin: float | None = None,
        psd: bool = True,
    ) -> GramSpec:
        """Require ``poly`` SOS: poly = m'Qm with Q >= margin I (basis: half the Newton
        polytope of the structural support, pruned, unless given). ``psd=False`` leaves Q
        free for a caller that constrains it itself (e.g. Q >= t I with t maximised)."""
        if isinstance(poly, RationalPolynomial):
            poly = LinearPolynomial.constant(poly)
        basis = tuple(basis) if basis is not None else newton_basis(poly.support)
        spec = GramSpec(name, poly.variables, basis, "condition", margin)
        gram = self._new_gram(spec, psd)
        self._match(poly - gram)
        return spec

    def _match(self, difference: LinearPolynomial) -> None:
        """Every coefficient of ``difference`` (affine in the blocks) is zero."""
        rows = sorted(difference.support)
        if not rows:
            return
        index = {m: k for k, m in enumerate(rows)}
        cp = self._cp
        total = None
        for (param, block), monos in difference.parts.items():
            r, c, v = [], [], []
            for m, weights in monos.items():
                for i, w in weights.items():
                    r.append(index[m])
                    c.append(i)
                    v.append(float(w))
            M = sparse.csr_matrix((v, (r, c)), shape=(len(rows), self._sizes[block]))
            if block == ONE:
                term = cp.Constant(M @ np.ones(1))
            else:
                term = cp.Constant(M) @ self._blocks[block]
            if param is not None:
                term = self._parameters[param] * term
            total = term if total is None else total + term
        if not total.variables():
            raise ValueError("a fixed polynomial is matched against no decision variable")
        self._constraints.append(total == 0)

    def s_procedure(
        self,
        name: str,
        constraints: Sequence[RationalPolynomial],
        variables: Sequence[sp.Symbol],
        bases: Sequence[Sequence[Monomial]],
        margin: float | None = None,
    ) -> LinearPolynomial:
        """sum_j s_j g_j with SOS multipliers s_j over ``bases[j]`` (to subtract from p)."""
        terms = []
        for j, (g, basis) in enumerate(zip(constraints, bases, strict=True)):
            s = self.sos_polynomial(f"{name}{j}", variables, basis, margin)
            terms.append(s.times(g.lift(variables) if g.variables != tuple(variables) else g))
        return sum_linear(terms, variables)

    def add_constraint(self, constraint) -> None:
        """A plain cvxpy constraint over the blocks (e.g. an LMI on a matrix variable)."""
        if self._problems:
            raise RuntimeError("the program is already compiled")
        self._constraints.append(constraint)

    def minimize(self, expr) -> None:
        self._objective = self._cp.Minimize(expr)

    def maximize(self, expr) -> None:
        self._objective = self._cp.Maximize(expr)

    # -- solving -----------------------------------------------------------------------
    @property
    def grams(self) -> dict[str, GramSpec]:
        return dict(self._grams)

    @property
    def size(self) -> int:
        """The number of scalar Gram unknowns, sum N(N+1)/2 (what decides the backend)."""
        return sum(s.size * (s.size + 1) // 2 for s in self._grams.values())

    def solver_order(self, solver: str = "auto") -> list[str]:
        """The backends to try, first choice first: ``auto`` picks by :attr:`size`."""
        import cvxpy as cp

        installed = set(cp.installed_solvers())
        if solver.lower() == "auto":
            first = "CLARABEL" if self.size <= CLARABEL_MAX_SIZE else "SCS"
        else:
            first = solver.upper()
        if first not in SOLVER_OPTIONS:
            raise ValueError(f"unknown SOS backend {solver!r} (clarabel, scs or auto)")
        order = [s for s in (first, "CLARABEL", "SCS") if s in installed]
        if not order:
            raise RuntimeError(f"neither clarabel nor SCS is installed ({sorted(installed)})")
        return list(dict.fromkeys(order))

    def problem(self, solver: str):
        """The cvxpy Problem for ``solver``, built on first use and then reused."""
        solver = solver.upper()
        if solver not in self._problems:
            objective = self._objective or self._cp.Minimize(0)
            self._problems[solver] = self._cp.Problem(objective, list(self._constraints))
            self.builds += 1
        return self._problems[solver]

    def solve(self, solver: str) -> SosSolution:
        """Solve with one backend; values are returned whatever the status (advice)."""
        cp = self._cp
        solver = solver.upper()
        problem = self.problem(solver)
        self.eta.value = self.margins.get(solver, DEFAULT_MARGIN)
        start = time.perf_counter()
        try:
            with warnings.catch_warnings():  # the status says it: inaccurate answers are checked
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                problem.solve(solver=solver, **SOLVER_OPTIONS.get(solver, {}))
        except cp.error.SolverError as exc:
            seconds = time.perf_counter() - start
            return SosSolution(solver, f"solver error ({exc})", seconds, None, None, self.grams)
        seconds = time.perf_counter() - start
        status = str(problem.status)
        values = self._values()
        objective = None
        if values is not None and problem.value is not None:
            objective = float(problem.value)
        if status in ("infeasible", "unbounded", "infeasible_inaccurate"):
            values = None
        return SosSolution(solver, status, seconds, objective, values, self.grams)

    def _values(self) -> dict[str, np.ndarray] | None:
        out = {}
        for name, expr in self._blocks.items():
            if name == ONE:
                continue
            value = expr.value
            if value is None:
                return None
            out[name] = np.asarray(value, dtype=float).ravel(order="F")
        return out


# ---------------------------------------------------------------------------------------
# domains


def symmetric_box_constraints(
    variables: Sequence[sp.Symbol], bounds: Sequence[object | None]
) -> list[RationalPolynomial]:
    """g_i = b_i^2 - z_i^2 >= 0 for each bounded coordinate (|z_i| <= b_i)."""
    out = []
    for k, b in enumerate(bounds):
        if b is None:
            continue
        b = _positive(b)
        z = RationalPolynomial.variable(variables, k)
        out.append(RationalPolynomial.constant(variables, b * b) - z * z)
    return out


def box_constraints(
    variables: Sequence[sp.Symbol], box: Sequence[tuple[object, object]]
) -> list[RationalPolynomial]:
    """g_i = (hi_i - z_i)(z_i - lo_i) >= 0 for lo_i <= z_i <= hi_i."""
    out = []
    for k, (lo, hi) in enumerate(box):
        lo, hi = _rational(lo), _rational(hi)
        if not lo < hi:
            raise ValueError(f"empty or degenerate interval [{lo}, {hi}] for {variables[k]}")
        z = RationalPolynomial.variable(variables, k)
        one = RationalPolynomial.constant(variables, 1)
        out.append((one.scale(hi) - z) * (z - one.scale(lo)))
    return out


def ellipsoid_constraint(
    variables: Sequence[sp.Symbol], P: object, beta: object
) -> RationalPolynomial:
    """g = beta - z'Pz >= 0 (P symmetric, exact rationals)."""
    from romsynth.core import exact

    Pm = exact.to_rational_matrix(P)
    n = len(variables)
    terms: dict[Monomial, Fraction] = {(0,) * n: _rational(beta)}
    for i in range(n):
        for j in range(n):
            m = [0] * n
            m[i] += 1
            m[j] += 1
            terms[tuple(m)] = terms.get(tuple(m), Fraction(0)) - Pm[i][j]
    return RationalPolynomial.from_dict(variables, terms)


def multiplier_basis(nvars: int, degree: int, min_degree: int = 0) -> tuple[Monomial, ...]:
    """All monomials of degree min_degree..degree/2 (the basis of a degree-``degree`` s)."""
    return monomials(nvars, min_degree, degree // 2)


def _rational(value: object) -> Fraction:
    from romsynth.core import exact

    return exact.to_fraction(value)


def _positive(value: object) -> Fraction:
    v = _rational(value)
    if v <= 0:
        raise ValueError(f"a bound must be positive, got {v}")
    return v

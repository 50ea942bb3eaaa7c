"""Exact a posteriori checks of SOS certificates (no solver is trusted).

An SDP solver returns a float Gram matrix Q with p ~ m'Qm; that proves nothing. Two exact
tests turn it into a proof that p is a sum of squares, p = m'Gm with G PSD exactly:

(a) Löfberg's margin test ("Pre- and post-processing sum-of-squares programs in practice",
    IEEE TAC 54, 2009). Round Q to Q_r (multiples of 2^-40 relative to its largest entry),
    let e = p - m'Q_r m (exact coefficient residual), r = max_alpha |e_alpha| and N the basis
    size. Put each e_alpha into one Gram entry that produces z^alpha (the diagonal entry when
    alpha = 2 beta, else e_alpha / 2 in a symmetric pair): this Delta has |Delta_ij| <= r, so
    ||Delta||_2 <= ||Delta||_F <= N r, and G = Q_r + Delta satisfies m'Gm = p exactly. If
    Q_r - N r I is PSD (decided exactly), G >= Q_r - N r I >= 0.
(b) Peyrl and Parrilo ("Computing sum of squares decompositions with rational
    coefficients", Theor. Comput. Sci. 409, 2008). Round Q to a rational grid 1/D (a few
    D, fine to coarse), then project orthogonally (Frobenius) onto the affine set
    {G : m'Gm = p}: for each monomial alpha with pairs S_alpha = {(i, j) : m_i + m_j = alpha},
    add (p_alpha - sum_S_alpha G_ij) / |S_alpha| to every entry of S_alpha. The result
    matches p exactly; it is a proof when it is PSD, which is tested exactly, singular
    matrices included. Coarse grids recover exact singular Gram matrices (e.g. (x^2 - y^2)^2).

Exact PSD test: for a symmetric rational G, det(tI - G) has only real roots; G is PSD with
nullity k iff t^k divides it and the remaining coefficients alternate strictly in sign
(Descartes' rule of signs; for PSD the coefficients are the signed elementary symmetric
functions of the positive eigenvalues). The characteristic polynomial is computed exactly by
python-flint. A margin s > 0 is proved by the same test on G - s I.

Only a passed check may be labelled ``sdp+check`` (docs/method.md, section 7).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import flint
import numpy as np
import sympy as sp

from romsynth.sos.basis import gram_products, newton_basis
from romsynth.sos.polynomials import Monomial, RationalPolynomial, add_monomials

__all__ = [
    "SDP_CHECK",
    "NUMERICAL",
    "GramProof",
    "SosDecomposition",
    "check_gram",
    "exact_gram",
    "ldl_squares",
    "gram_polynomial",
    "is_psd_exact",
    "rational_gram",
    "sos_decomposition",
]

SDP_CHECK = "sdp+check"
NUMERICAL = "numerical only"
LOFBERG_BITS = 40
ROUNDING_DENOMINATORS = (2**32, 2**20, 720720, 2**10, 2**6, 12)
NOT_SOS_TOLERANCE = 1e-6  # sos_decomposition: a solver's max t below -this is not retried

RationalMatrix = list[list[Fraction]]


@dataclass(frozen=True)
class GramProof:
    """The outcome of the exact check of one Gram matrix.

    Attributes
    ----------
    method
        ``"margin"`` (Löfberg's test passed), ``"rounding"`` (Peyrl-Parrilo projection) or
        ``"none"`` (neither: nothing is proved).
    holds
        True when ``gram`` is an exact PSD matrix with m'Gm = p.
    margin
        A proven lower bound on lambda_min(gram) (0 for a singular or barely definite G).
    residual
        r = max |p - m'Q_r m| for the solver's matrix Q rounded (Löfberg's r).
    margin_test
        Whether Löfberg's test (lambda_min(Q_r) >= N r, exactly) passed.
    denominator
        The rounding grid 1/D of the Peyrl-Parrilo route (None otherwise).
    nullity
        The exact nullity of ``gram`` (when ``holds``).
    """

    method: str
    holds: bool
    margin: Fraction
    residual: Fraction
    basis: tuple[Monomial, ...]
    gram: RationalMatrix | None
    margin_test: bool
    denominator: int | None
    nullity: int | None
    estimate: float
    detail: str

    @property
    def label(self) -> str:
        return SDP_CHECK if self.holds else NUMERICAL


# ---------------------------------------------------------------------------------------
# exact linear algebra on flint rationals


def _fq(x: Fraction | int) -> flint.fmpq:
    x = Fraction(x)
    return flint.fmpq(x.numerator, x.denominator)


def _fraction(x: flint.fmpq) -> Fraction:
    return Fraction(int(x.p), int(x.q))


def rational_gram(Q: np.ndarray, denominator: int) -> list[list[flint.fmpq]]:
    """Q symmetrised and rounded to the nearest multiples of 1 / denominator (exact)."""
    Q = np.asarray(Q, dtype=float)
    S = (Q + Q.T) / 2
    n = S.shape[0]
    ints = np.rint(S * denominator)
    return [[flint.fmpq(int(ints[i, j]), denominator) for j in range(n)] for i in range(n)]


def exact_gram(Q: np.ndarray) -> list[list[flint.fmpq]]:
    """The rounding of a solver's Gram matrix that the margin test uses: symmetrised, to
    multiples of 2^-40 times the power of two just below its largest entry."""
    return rational_gram(Q, _relative_denominator(Q))


def _relative_denominator(Q: np.ndarray) -> int:
    top = float(np.max(np.abs(Q))) if np.size(Q) else 1.0
    shift = math.floor(math.log2(top)) if top > 0 else 0
    return 2 ** max(LOFBERG_BITS - shift, 1)


def is_psd_exact(G: Sequence[Sequence[object]], shift: object = 0) -> tuple[bool, int]:
    """Is G - shift I PSD? Exact (Descartes' rule on det(tI - G + shift I), module
    docstring). Returns (psd, nullity); the nullity is meaningful only when psd."""
    n = len(G)
    if n == 0:
        return True, 0
    if any(G[i][j] != G[j][i] for i in range(n) for j in range(i)):
        raise ValueError("the PSD test needs an exactly symmetric matrix")
    s = _fq(shift) if not isinstance(shift, flint.fmpq) else shift
    M = flint.fmpq_mat(n, n)
    for i in range(n):
        row = G[i]
        for j in range(n):
            v = row[j]
            M[i, j] = v if isinstance(v, flint.fmpq) else _fq(v)
        M[i, i] = M[i, i] - s
    coeffs = M.charpoly().coeffs()  # c_0, ..., c_n (c_n = 1)
    k = 0
    while k < n and coeffs[k] == 0:
        k += 1
    for j in range(k, n + 1):
        c = coeffs[j]
        if c == 0 or (c > 0) != ((n - j) % 2 == 0):
            return False, k
    return True, k


def _float_min_eig(G: Sequence[Sequence[object]]) -> float:
    if not len(G):
        return math.inf
    F = np.array([[float(v) for v in row] for row in G])
    return float(np.linalg.eigvalsh((F + F.T) / 2).min())


def _prove_margin(
    G, estimate: float, floor: flint.fmpq | None = None
) -> tuple[bool, Fraction, int]:
    """Prove G - (floor + s) I PSD for the largest s tried (s = estimate/2, /16, then 0)."""
    base = floor if floor is not None else flint.fmpq(0)
    for factor in (2, 16):
        if estimate > 0:
            s = Fraction(estimate / factor).limit_denominator(2**40)
            if s > 0:
                ok, nullity = is_psd_exact(G, base + _fq(s))
                if ok:
                    return True, s, 0
    ok, nullity = is_psd_exact(G, base)
    return ok, Fraction(0), nullity


def gram_polynomial(
    variables: Sequence[sp.Symbol], basis: Sequence[Monomial], G: Sequence[Sequence[object]]
) -> RationalPolynomial:
    """m(z)' G m(z) exactly."""
    out: dict[Monomial, Fraction] = {}
    for i, a in enumerate(basis):
        for j, b in enumerate(basis):
            v = G[i][j]
            if v:
                m = add_monomials(a, b)
                out[m] = out.get(m, Fraction(0)) + (
                    _fraction(v) if isinstance(v, flint.fmpq) else Fraction(v)
                )
    return RationalPolynomial.from_dict(tuple(variables), out)


def _residuals(p: RationalPolynomial, products, G) -> dict[Monomial, flint.fmpq]:
    coeff = p.coefficients
    out = {}
    for alpha, pairs in products.items():
        total = flint.fmpq(0)
        for i, j in pairs:
            total += G[i][j]
        out[alpha] = _fq(coeff.get(alpha, 0)) - total
    return out


# ---------------------------------------------------------------------------------------
# the two tests


def _failure(basis, detail: str, residual=Fraction(0), estimate=math.nan) -> GramProof:
    return GramProof(
        method="none", holds=False, margin=Fraction(0), residual=residual, basis=basis,
        gram=None, margin_test=False, denominator=None, nullity=None, estimate=estimate,
        detail=detail,
    )  # fmt: skip


def _lofberg(p, basis, products, Q: np.ndarray, estimate: float):
    """Löfberg's test: (proof or None, residual r, detail)."""
    n = len(basis)
    Qr = exact_gram(Q)
    res = _residuals(p, products, Qr)
    r = max((abs(v) for v in res.values()), default=flint.fmpq(0))
    bound = r * n
    if estimate <= 0 or estimate < 0.99 * float(bound):
        return None, _fraction(r), f"lambda_min(Q) ~ {estimate:.3e} < N r = {float(bound):.3e}"
    ok, margin, _ = _prove_margin(Qr, estimate - float(bound), floor=bound)
    if not ok:
        return None, _fraction(r), f"exact test: Q_r - N r I is not PSD (N r = {float(bound):.3e})"
    G = [row[:] for row in Qr]
    index = {m: k for k, m in enumerate(basis)}
    for alpha, e in res.items():
        if e == 0:
            continue
        half = tuple(a // 2 for a in alpha)
        if all(a % 2 == 0 for a in alpha) and half in index:
            k = index[half]
            G[k][k] += e
        else:
            i, j = next((i, j) for i, j in products[alpha] if i != j)
            G[i][j] += e / 2
            G[j][i] += e / 2
    proof = GramProof(
        method="margin", holds=True, margin=margin, residual=_fraction(r), basis=basis,
        gram=_to_fractions(G), margin_test=True, denominator=None, nullity=0,
        estimate=estimate, detail=f"lambda_min(Q_r) >= N r = {float(bound):.3e} proved exactly",
    )  # fmt: skip
    return proof, _fraction(r), proof.detail


def _peyrl_parrilo(p, products, Q: np.ndarray, denominators: Sequence[int]):
    """Round, project, test PSD exactly; returns (G, margin, nullity, D) or None."""
    for D in denominators:
        G = rational_gram(Q, D)
        for alpha, e in _residuals(p, products, G).items():
            if e == 0:
                continue
            share = e / len(products[alpha])
            for i, j in products[alpha]:
                G[i][j] += share
        estimate = _float_min_eig(G)
        if estimate < -1e-12 * max(1.0, float(np.max(np.abs(Q)))):
            continue  # clearly not PSD: skip the exact test
        ok, margin, nullity = _prove_margin(G, estimate)
        if ok:
            return G, margin, nullity, D
    return None


def check_gram(
    p: RationalPolynomial,
    basis: Sequence[Monomial],
    Q: np.ndarray,
    denominators: Sequence[int] = ROUNDING_DENOMINATORS,
) -> GramProof:
    """Prove p = m'Gm with G PSD exactly, from a solver's Gram matrix Q (module docstring).

    Parameters
    ----------
    p
        The exact polynomial (every decision variable already replaced by a rational).
    basis
        The monomials m of the Gram matrix.
    Q
        The solver's (float) Gram matrix, N x N.
    denominators
        The rounding grids tried by the Peyrl-Parrilo route, in order.

    Returns
    -------
    GramProof
        ``holds`` only when an exact PSD G with m'Gm = p was found; the test that found it
        is ``method`` (Löfberg's margin test first, then rounding and projection).
    """
    basis = tuple(tuple(m) for m in basis)
    n = len(basis)
    Q = np.asarray(Q, dtype=float).reshape(n, n) if n else np.zeros((0, 0))
    products = gram_products(basis)
    missing = sorted(set(p.support) - set(products))
    if missing:
        return _failure(basis, f"monomials {missing[:5]} of p are not products of the basis")
    if n == 0:  # p = 0 with an empty basis
        return GramProof("margin", True, Fraction(0), Fraction(0), basis, [], True, None, 0,
                         math.inf, "p = 0")  # fmt: skip
    if not np.all(np.isfinite(Q)):
        return _failure(basis, "the solver's Gram matrix is not finite")
    estimate = _float_min_eig(Q)
    proof, r, detail = _lofberg(p, basis, products, Q, estimate)
    if proof is not None:
        return proof
    found = _peyrl_parrilo(p, products, Q, denominators)
    if found is None:
        return _failure(
            basis,
            f"margin test failed ({detail}); no rounding in 1/{list(denominators)} gave a PSD "
            "projection",
            r,
            estimate,
        )
    G, margin, nullity, D = found
    return GramProof(
        method="rounding", holds=True, margin=margin, residual=r, basis=basis,
        gram=_to_fractions(G), margin_test=False, denominator=D, nullity=nullity,
        estimate=estimate,
        detail=f"margin test failed ({detail}); rounded to 1/{D}, projected, PSD exactly "
        f"(nullity {nullity})",
    )  # fmt: skip


def _to_fractions(G) -> RationalMatrix:
    return [[_fraction(v) for v in row] for row in G]


# ---------------------------------------------------------------------------------------
# plain polynomials


@dataclass(frozen=True)
class SosDecomposition:
    """The result of :func:`sos_decomposition`: p = m'Gm when ``proof.holds``.

    ``solver`` is the backend whose answer was checked; ``status`` is its own word (advice).
    """

    polynomial: RationalPolynomial
    basis: tuple[Monomial, ...]
    proof: GramProof
    solver: str
    status: str
    seconds: float
    check_seconds: float
    eigenvalue_margin: float | None  # the solver's max t with Q >= t I (advice)

    @property
    def holds(self) -> bool:
        return self.proof.holds

    @property
    def label(self) -> str:
        return self.proof.label

    def squares(self) -> list[tuple[Fraction, sp.Expr]]:
        """p = sum_k d_k q_k(z)^2 with d_k > 0 and exact q_k, from an exact LDL' of G."""
        if not self.proof.holds:
            raise ValueError("no proof: nothing to decompose")
        return ldl_squares(self.polynomial.variables, self.basis, self.proof.gram)


def ldl_squares(variables, basis, G: RationalMatrix) -> list[tuple[Fraction, sp.Expr]]:
    """Exact LDL' of a PSD G (zero pivots must have zero rows); returns the squares."""
    n = len(G)
    a = [[Fraction(v) for v in row] for row in G]
    m = [sp.Mul(*[v**e for v, e in zip(variables, mono, strict=True)]) for mono in basis]
    out = []
    for k in range(n):
        d = a[k][k]
        if d == 0:
            if any(a[k][j] for j in range(k, n)):
                raise ValueError("not PSD")
            continue
        if d < 0:
            raise ValueError("not PSD")
        row = [a[k][j] / d for j in range(n)]
        q = sum(
            (
                sp.Rational(row[j].numerator, row[j].denominator) * m[j]
                for j in range(k, n)
                if row[j]
            ),
            sp.Integer(0),
        )
        out.append((d, q))
        for i in range(k + 1, n):
            f = a[i][k]
            if f:
                for j in range(k, n):
                    a[i][j] -= f * row[j]
    return out


def _solve_and_check(program, p: RationalPolynomial, basis: tuple, solver: str) -> tuple:
    """(solution, exact proof or None, seconds of the check) from the backends in order.

    Stops at the first answer whose Gram matrix passes the exact check, or that is
    clearly not SOS in this basis (t < -NOT_SOS_TOLERANCE: another backend would not help).
    """
    last = None
    for name in program.solver_order(solver):
        sol = program.solve(name)
        if sol.values is None:
            last = (sol, None, 0.0)
            continue
        if float(sol.values["t"][0]) < -NOT_SOS_TOLERANCE:
            # Clearly not SOS in this basis: check (it fails) and do not try another backend.
            last = (sol, check_gram(p, basis, sol.gram("p")), 0.0)
            break
        start = time.perf_counter()
        proof = check_gram(p, basis, sol.gram("p"))
        seconds = time.perf_counter() - start
        last = (sol, proof, seconds)
        if proof.holds:
            break
    return last


def sos_decomposition(
    expr: object,
    variables: Sequence[sp.Symbol],
    solver: str = "auto",
    basis: Sequence[Monomial] | None = None,
) -> SosDecomposition:
    """Find and exactly check an SOS decomposition of a fixed polynomial.

    The program maximises t subject to p = m'Qm, Q >= t I, t <= 1 (always feasible; t < 0
    says p is numerically not SOS in this basis; the most interior Gram matrix favours the
    margin test); the basis is half the Newton polytope, pruned,
    unless given. Backends as in :mod:`romsynth.sos.program` (fallback to the other one when
    the first answer fails the check).
    """
    from romsynth.sos.program import SosProgram

    p = RationalPolynomial.from_sympy(expr, variables)
    basis = tuple(basis) if basis is not None else newton_basis(p.support)
    if not p.support <= set(gram_products(basis)):  # e.g. odd degree: no Gram matrix exists
        proof = check_gram(p, basis, np.zeros((len(basis), len(basis))))
        return SosDecomposition(p, basis, proof, "none", "not solved", 0.0, 0.0, None)
    program = SosProgram(margin=0.0)
    t = program.variable("t")[0]
    program.add_sos("p", p, basis=basis, psd=False)
    if basis:
        program.add_constraint(program.gram_variable("p") >> t * np.eye(len(basis)))
    program.add_constraint(t <= 1)
    program.maximize(t)
    sol, proof, seconds = _solve_and_check(program, p, basis, solver)
    if proof is None:
        proof = GramProof(
            "none",
            False,
            Fraction(0),
            Fraction(0),
            basis,
            None,
            False,
            None,
            None,
            math.nan,
            f"no solver answer ({sol.status})",
        )
    t_value = float(sol.values["t"][0]) if sol.values is not None else None
    return SosDecomposition(p, basis, proof, sol.solver, sol.status, sol.seconds, seconds, t_value)

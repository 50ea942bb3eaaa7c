"""The LMI route: V = z'Pz from the bounded-real decay LMI (docs/method.md, section 3).

For a trial decay rate lambda, solve

    minimize gamma  s.t.  [[A'P + PA + lambda P, P E], [E'P, -gamma I]] <= 0,
                          P - rho C'C >= 0,            rho = 1,

so that V = z'Pz satisfies (lyap1) V >= rho ||psi - kappa||^2 and (lyap2)
Vdot <= -lambda V + gamma ||w||^2, i.e. iota = gamma wbar^2. It is solved in Q = P^-1
with a small margin eta inside the cone, so that the exact a posteriori check
(:func:`check_solution`) can prove both inequalities for P = Q^-1 with a stated margin.
When w vanishes identically (E is dropped) it maximises lambda_min(Q) instead.

lambda enters bilinearly, so it is swept over (alpha, -2 max Re eig A); the program is
built once with cvxpy Parameters. Solver answers are advice: only :func:`check_solution`
turns them into a condition labelled ``sdp+check``.

Solver faults (docs/security.md): no usable solver installed raises
:class:`~romsynth.core.errors.SolverUnavailableError` (exit 3, naming the solver); a
``SolverError`` or an answer the check refuses moves on to the fallback solver (SCS),
and the answer records which solver gave it (``solver``) and what failed before
(``fallback``); ``optimal_inaccurate`` answers are kept as advice for the exact check;
an answer holding NaN or inf (or a singular Q) is no answer; ``infeasible`` is no answer
and ends the attempt at that lambda. Non-finite problem data (A, E, C beyond floating-point
range) is bad input: :class:`~romsynth.core.errors.ProblemError` (exit 2).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from romsynth.core import enclosed, exact
from romsynth.core.errors import ProblemError, SolverUnavailableError

__all__ = [
    "SectorProgram",
    "SectorCheck",
    "check_sector_solution",
    "LmiAnswer",
    "LmiCheck",
    "BoundedRealProgram",
    "decay_grid",
    "check_solution",
    "max_decay",
    "FALLBACK_SOLVER",
]

ETA = 1e-7
FALLBACK_SOLVER = "SCS"
# SCS runs to its iteration limit on points it cannot solve; bounded so a sweep stays fast.
_SOLVER_OPTIONS = {"SCS": {"max_iters": 5000}}


@dataclass(frozen=True)
class LmiAnswer:
    """One solve of the program at a fixed lambda.

    ``status`` is the solver's own word (advice only); ``P`` and ``gamma`` are None when
    the solver found no answer (``status`` then says why, for every solver tried).
    ``solver`` is the solver the answer came from; ``fallback`` says what failed on the
    solvers tried before it (empty when the first solver answered).
    """

    decay: float
    gamma: float | None
    P: np.ndarray | None
    solver: str
    status: str
    seconds: float
    tau: float | None = None  # the S-procedure multiplier of the sector route
    fallback: str = ""

    @property
    def found(self) -> bool:
        return self.P is not None and self.gamma is not None

    @property
    def source(self) -> str:
        """Which solver answered, its status, and what failed before it, in words."""
        text = f"{self.solver} ({self.status})"
        return text + (f", after {self.fallback}" if self.fallback else "")


@dataclass(frozen=True)
class LmiCheck:
    """The exact a posteriori check of an answer (independent of the solver).

    ``P`` and ``gamma`` are the exact rationals that were checked (gamma rounded up from
    the solver's value); ``lyap2`` proves the decay LMI <= -margin I, ``lyap1`` proves
    P - rho C'C >= margin I.
    """

    decay: Fraction
    gamma: Fraction
    rho: Fraction
    P: exact.RationalMatrix
    lyap2: exact.DefinitenessProof
    lyap1: exact.DefinitenessProof

    @property
    def holds(self) -> bool:
        return self.lyap2.holds and self.lyap1.holds


def max_decay(A: np.ndarray) -> float:
    """-2 max Re eig(A): the supremum of decay rates of V = z'Pz for zdot = A z."""
    A = finite_data(A=A)[0]
    return float(-2.0 * np.max(np.linalg.eigvals(A).real))


def decay_supremum(A: object) -> tuple[object, float]:
    """-2 max Re eig(A) exactly (a sympy number) and as a float, or (None, float).

    Exact when sympy finds every eigenvalue in closed form from the factored
    characteristic polynomial (factors up to degree 2: no Cardano or Ferrari formulas),
    e.g. ``2*sqrt(10)`` for A = -sqrt(10) I; otherwise only the float of
    :func:`max_decay` (numerical eigenvalues) is known.
    """
    import sympy as sp

    numeric = max_decay(np.array(A, dtype=float))
    M = sp.Matrix(A)
    chi = M.charpoly()  # a PurePoly in its own generator
    roots = sp.roots(chi.as_expr(), chi.gens[0], cubics=False, quartics=False)
    if sum(roots.values()) != M.shape[0]:
        return None, numeric
    parts = [sp.nsimplify(sp.re(r)) if r.is_Rational else sp.re(r) for r in roots]
    values = [sp.N(p, 60) for p in parts]
    best = max(range(len(parts)), key=lambda i: values[i])
    rivals = [i for i in range(len(parts)) if i != best and abs(values[i] - values[best]) < 1e-40]
    if any(sp.simplify(parts[i] - parts[best]) != 0 for i in rivals):
        return None, numeric  # two real parts too close to order without more work
    top = sp.simplify(-2 * parts[best])
    return top, float(top)


def finite_data(**matrices: object) -> list[np.ndarray]:
    """The matrices as floats; ProblemError (exit 2) when an entry is NaN or beyond range.

    A, E and C are exact; an entry such as exp(1400) (a gain squared, a huge parameter)
    has no floating-point value, and no solver or eigenvalue routine can use it.
    """
    out = []
    for name, m in matrices.items():
        try:
            arr = np.array(m, dtype=float)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ProblemError(
                f"the error dynamics matrix {name} has an entry that is not a real number "
                f"({exc}); it comes from fom.dynamics, interface.control and "
                "certificate.error_coordinates"
            ) from None
        bad = np.argwhere(~np.isfinite(arr)) if arr.size else []
        if len(bad):
            where = "][".join(str(int(k)) for k in bad[0])
            exact_entry = _entry_text(m, tuple(int(k) for k in bad[0]))
            raise ProblemError(
                f"the error dynamics matrix {name}[{where}] = {exact_entry} is "
                f"{arr[tuple(bad[0])]} in floating point (beyond +-1.8e308): the numbers in "
                "fom.dynamics, interface.control and certificate.error_coordinates are too "
                "large for the solver; rescale the problem (other units) or lower the gains"
            )
        out.append(arr)
    return out


def _entry_text(m: object, index: tuple[int, ...]) -> str:
    try:
        entry = m[index] if len(index) > 1 else m[index[0]]  # type: ignore[index]
    except Exception:  # noqa: BLE001 - only for the message
        return "?"
    text = str(entry)
    return text if len(text) <= 60 else text[:57] + "..."


def decay_grid(alpha: float, top: float, samples: int) -> np.ndarray:
    """Trial lambdas in (alpha, top): a uniform grid plus points crowding both ends."""
    t = np.linspace(0.02, 0.98, max(samples - 8, 3))
    ends = np.array([1e-3, 1e-2, 0.99, 0.995, 0.999, 0.9995, 0.9999, 0.99999])
    t = np.unique(np.concatenate([t, ends]))
    return alpha + t * (top - alpha)


class BoundedRealProgram:
    """The program above, compiled once; :meth:`solve` re-solves at a new lambda."""

    def __init__(self, A: object, E: object, C: object, solver: str = "clarabel"):
        import cvxpy as cp

        self._cp = cp
        self.exact_data = (A, E, C)
        self.A, self.E, self.C = finite_data(A=A, E=E, C=C)
        p = self.A.shape[0]
        q = self.E.shape[1] if self.E.size else 0
        self.with_disturbance = q > 0
        # Solved in Q = P^-1 (congruence with diag(Q, I)): the decay LMI becomes
        # [[AQ + QA' + lambda Q, E], [E', -gamma I]] <= 0 and P >= C'C becomes C Q C' <= I.
        # This form was far better conditioned for clarabel on the hopper (checked answers
        # up to lambda = 10.7 where the P form failed above 5.7).
        self.Q = cp.Variable((p, p), symmetric=True)
        self.gamma = cp.Variable(nonneg=True)
        self.decay = cp.Parameter(nonneg=True)
        Q, A_ = self.Q, self.A
        top_left = A_ @ Q + Q @ A_.T + self.decay * Q
        if self.with_disturbance:
            M = cp.bmat([[top_left, self.E], [self.E.T, -self.gamma * np.eye(q)]])
            objective = cp.Minimize(self.gamma)
        else:
            M = top_left
            objective = cp.Maximize(cp.lambda_min(Q))
        n, k = M.shape[0], self.C.shape[0]
        constraints = [
            (M + M.T) / 2 << -ETA * np.eye(n),
            self.C @ Q @ self.C.T << (1 - ETA) * np.eye(k),
            Q >> ETA * np.eye(p),
        ]
        self.problem = cp.Problem(objective, constraints)
        self.solver_names = _solver_order(solver)

    def solve(self, decay: float) -> LmiAnswer:
        """Solve at ``decay``; tries the configured solver, then the fallback (SCS).

        A ``SolverError``, a status without an answer, or an answer holding NaN or inf
        moves on to the next solver; ``infeasible`` ends the attempt (no answer).
        """
        self.decay.value = float(decay)
        failures: list[str] = []
        for name in self.solver_names:
            start = time.perf_counter()
            try:
                self.problem.solve(solver=name, **_SOLVER_OPTIONS.get(name, {}))
            except self._cp.error.SolverError as exc:
                failures.append(f"{name}: solver error ({_short(exc)})")
                continue
            status = str(self.problem.status)
            seconds = time.perf_counter() - start
            fallback = "; ".join(failures)
            if status in ("optimal", "optimal_inaccurate") and self.Q.value is not None:
                answer = self._answer(decay, name, status, seconds, fallback)
                if answer is not None:
                    return answer
                failures.append(
                    f"{name}: {status}, but the answer holds NaN or inf or a singular Q "
                    "(treated as no answer)"
                )
                continue
            if status in ("infeasible", "infeasible_inaccurate"):
                return LmiAnswer(decay, None, None, name, status, seconds, fallback=fallback)
            failures.append(f"{name}: {status}")
        return LmiAnswer(
            decay, None, None, self.solver_names[-1], "; ".join(failures) or "not run", 0.0
        )

    def _answer(
        self, decay: float, name: str, status: str, seconds: float, fallback: str
    ) -> LmiAnswer | None:
        """The solver's Q and gamma as an answer in P = Q^-1; None when not finite."""
        gamma = self.gamma.value if self.with_disturbance else 0.0
        if gamma is None:
            return None
        gamma = float(np.asarray(gamma, dtype=float))
        Q = np.array(self.Q.value, dtype=float)
        if not (np.all(np.isfinite(Q)) and math.isfinite(gamma)):
            return None
        try:
            P = np.linalg.inv((Q + Q.T) / 2)
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(P)):
            return None
        return LmiAnswer(decay, gamma, (P + P.T) / 2, name, status, seconds, fallback=fallback)

    def solve_checked(self, decay: float) -> tuple[LmiAnswer, LmiCheck | None]:
        """Solve, then check exactly; when the first solver's answer fails the check (or
        there is none: a solver error, NaN), try the next one (SCS) and check that too.
        Returns the first answer that passes, with ``fallback`` saying what failed before
        it, or the last answer with its failed check (or None when no solver answered)."""
        answer, check = None, None
        failures: list[str] = []
        for name in self.solver_names:
            answer = self._solve_with(decay, name)
            if failures:
                answer = dataclasses.replace(answer, fallback="; ".join(failures))
            if not answer.found:
                if answer.status.startswith("infeasible"):
                    return answer, None
                failures.append(answer.status)
                continue
            check = self._check(answer)
            if check.holds:
                return answer, check
            failures.append(f"{name}: {answer.status}, answer refused by the exact check")
        if answer is not None and not answer.found and len(failures) > 1:
            answer = dataclasses.replace(answer, status="; ".join(failures), fallback="")
        return answer, check

    def _check(self, answer: LmiAnswer) -> LmiCheck:
        return check_solution(answer, *self.exact_data)

    def _solve_with(self, decay: float, name: str) -> LmiAnswer:
        saved = self.solver_names
        self.solver_names = [name]
        try:
            return self.solve(decay)
        finally:
            self.solver_names = saved


def _solver_order(solver: str) -> list[str]:
    """The configured solver, then the fallback, among those cvxpy has installed."""
    import cvxpy as cp

    installed = set(cp.installed_solvers())
    wanted = list(dict.fromkeys((solver.upper(), FALLBACK_SOLVER)))
    order = [s for s in wanted if s in installed]
    if not order:
        seen = ", ".join(sorted(installed)) or "none"
        raise SolverUnavailableError(
            f"no SDP solver for the LMI route: {solver.upper()} (certificate.options."
            f"solver) is not installed, nor the fallback {FALLBACK_SOLVER} (cvxpy sees: "
            f"{seen}); install one, e.g. pip install {solver.lower()} scs"
        )
    return order


def _short(exc: BaseException, limit: int = 200) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def check_solution(
    answer: LmiAnswer, A: object, E: object, C: object, gamma_slack: float = 1e-6
) -> LmiCheck:
    """Recompute both matrix inequalities exactly from the returned P, gamma, rho = 1.

    The solver's P is symmetrised exactly; gamma is rounded *up* by ``gamma_slack``
    (relative) before the check, and lambda is the exact rational of the float tried.
    Only the exact elimination decides. Irrational entries of A, E, C (a gain sqrt(10))
    are enclosed by rationals and the enclosure is accounted for (:func:`exact_data`).
    """
    if not answer.found:
        raise ValueError("no answer to check")
    A_, E_, C_ = exact_data(A, E, C)
    P = exact.symmetrize(exact.to_rational_matrix(answer.P))
    lam = exact.to_fraction(answer.decay)
    rho = Fraction(1)
    gamma = (
        exact.to_fraction(answer.gamma * (1 + gamma_slack) + 1e-12) if answer.gamma else Fraction(0)
    )
    top = decay_block(A_, P, exact.scale(lam, P))
    if E_ is not None:
        PE = enclosed.point(P) @ E_
        q = len(E_.mid[0])
        M = enclosed.block([[top, PE], [PE.T, enclosed.point(scaled_identity(q, -gamma))]])
    else:
        M = top
    lyap2 = prove_negative(M)
    CtC = (C_.T @ C_).symmetric()
    lyap1 = exact.prove_positive_semidefinite_with_margin(
        exact.add(P, exact.scale(-rho, CtC.mid)), CtC.spread() * rho
    )
    return LmiCheck(lam, gamma, rho, P, lyap2, lyap1)


def exact_data(A: object, E: object, C: object):
    """A, E (None when there is no disturbance input) and C as enclosed rational matrices.

    Rational entries are exact; an irrational constant is enclosed by
    :func:`romsynth.bounds.compiler.constant_interval` (accurate to 200 bits, outward rounded), and
    every check built from them proves its inequality for the whole enclosure.
    """
    from romsynth.bounds.compiler import constant_interval

    A_ = enclosed.enclosed(A, constant_interval)
    C_ = enclosed.enclosed(C, constant_interval)
    has_e = np.asarray(E).size and len(np.asarray(E, dtype=object)[0])
    E_ = enclosed.enclosed(E, constant_interval) if has_e else None
    return A_, E_, C_


def decay_block(
    A_: enclosed.EnclosedMatrix, P: exact.RationalMatrix, extra: exact.RationalMatrix
) -> enclosed.EnclosedMatrix:
    """A'P + PA + extra, for an exact P and an exact extra term (lambda P, tau L^2 I, ...)."""
    Pm = enclosed.point(P)
    return A_.T @ Pm + Pm @ A_ + enclosed.point(extra)


def prove_negative(M: enclosed.EnclosedMatrix) -> exact.DefinitenessProof:
    """Prove sym(M) <= -margin I for every matrix of the enclosure (exact elimination)."""
    S = M.symmetric()
    return exact.prove_negative_semidefinite_with_margin(S.mid, S.spread())


def scaled_identity(n: int, value: Fraction) -> exact.RationalMatrix:
    return exact.scale(value, exact.identity(n))


class SectorProgram(BoundedRealProgram):
    """The decay LMI with a sector-bounded remainder ||phi|| <= L ||z|| (S-procedure).

    In Q = P^-1 with eps_s = 1/tau (tau the S-procedure multiplier):
    [[A Q + Q A' + lambda Q + eps_s I, E, L Q], [E', -gamma I, 0], [L Q, 0, -eps_s I]] <= 0,
    equivalent (Schur complements) to the P form checked by :func:`check_sector_solution`:
    [[A'P + PA + lambda P + tau L^2 I, P E, P], [E'P, -gamma I, 0], [P, 0, -tau I]] <= 0,
    which gives Vdot <= -lambda V + gamma ||w||^2 whenever ||phi|| <= L ||z||.
    """

    def __init__(self, A, E, C, L: float, solver: str = "clarabel"):
        import cvxpy as cp

        self._cp = cp
        self.sector = float(L)
        self.exact_data = (A, E, C)
        self.A, self.E, self.C = finite_data(A=A, E=E, C=C)
        p = self.A.shape[0]
        q = self.E.shape[1] if self.E.size else 0
        self.with_disturbance = q > 0
        self.Q = cp.Variable((p, p), symmetric=True)
        self.gamma = cp.Variable(nonneg=True)
        self.eps_s = cp.Variable(nonneg=True)
        self.decay = cp.Parameter(nonneg=True)
        Q, A_ = self.Q, self.A
        I = np.eye(p)
        top = A_ @ Q + Q @ A_.T + self.decay * Q + self.eps_s * I
        LQ = self.sector * Q
        if self.with_disturbance:
            zq = np.zeros((q, p))
            M = cp.bmat(
                [
                    [top, self.E, LQ],
                    [self.E.T, -self.gamma * np.eye(q), zq],
                    [LQ, zq.T, -self.eps_s * I],
                ]
            )
        else:
            M = cp.bmat([[top, LQ], [LQ, -self.eps_s * I]])
            self.gamma = cp.Variable(nonneg=True)
        n, k = M.shape[0], self.C.shape[0]
        constraints = [
            (M + M.T) / 2 << -ETA * np.eye(n),
            self.C @ Q @ self.C.T << (1 - ETA) * np.eye(k),
            Q >> ETA * np.eye(p),
        ]
        objective = (
            cp.Minimize(self.gamma) if self.with_disturbance else cp.Maximize(cp.lambda_min(Q))
        )
        self.problem = cp.Problem(objective, constraints)
        self.solver_names = _solver_order(solver)

    def solve(self, decay: float) -> LmiAnswer:
        answer = super().solve(decay)
        if answer.found:
            eps_s = self.eps_s.value
            eps_s = math.nan if eps_s is None else float(np.asarray(eps_s, dtype=float))
            if not math.isfinite(eps_s):
                return dataclasses.replace(
                    answer,
                    P=None,
                    gamma=None,
                    status=f"{answer.solver}: {answer.status}, but the multiplier eps_s is "
                    f"{eps_s} (treated as no answer)",
                )
            tau = 1.0 / max(eps_s, 1e-300)
            answer = dataclasses.replace(answer, tau=tau)
        return answer

    def _check(self, answer: LmiAnswer) -> LmiCheck:
        return check_sector_solution(answer, *self.exact_data, self.sector)


def check_sector_solution(answer: LmiAnswer, A, E, C, L: float, gamma_slack: float = 1e-6):
    """Exact check of the P-form sector LMI for P = Q^-1 and tau = 1/eps_s (rationals)."""
    base = check_solution(answer, A, E, C, gamma_slack)
    P = base.P
    p = len(P)
    tau = exact.to_fraction(answer.tau)
    Lq = exact.to_fraction(float(L))
    A_, E_, _ = exact_data(A, E, C)
    top = decay_block(
        A_, P, exact.add(exact.scale(base.decay, P), scaled_identity(p, tau * Lq * Lq))
    )
    Pm, corner = enclosed.point(P), enclosed.point(scaled_identity(p, -tau))
    if E_ is not None:
        q = len(E_.mid[0])
        PE = Pm @ E_
        zero = enclosed.point([[Fraction(0)] * p for _ in range(q)])
        M = enclosed.block(
            [
                [top, PE, Pm],
                [PE.T, enclosed.point(scaled_identity(q, -base.gamma)), zero],
                [Pm, zero.T, corner],
            ]
        )
    else:
        M = enclosed.block([[top, Pm], [Pm, corner]])
    return SectorCheck(base.decay, base.gamma, base.rho, P, prove_negative(M), base.lyap1, tau, Lq)


@dataclass(frozen=True)
class SectorCheck(LmiCheck):
    """An exact check of the sector LMI: also the S-procedure multiplier tau and L used."""

    tau: Fraction = Fraction(0)
    sector: Fraction = Fraction(0)

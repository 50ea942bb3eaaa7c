"""The joint sector LMI: a remainder bounded by ||phi|| <= L ||z|| + L_w ||w|| (cert. doc, sec. 3).

When the local route's remainder depends on the disturbance w as well as on z (a
feed-forward that tilts the operating point, coefficients of rdot that vary along the
domain), the mean value theorem on D x W gives ||phi|| <= L ||z|| + L_w ||w||, hence the
quadratic constraint ||phi||^2 <= 2 L^2 ||z||^2 + 2 L_w^2 ||w||^2. With the S-procedure
multiplier tau >= 0, V = z'Pz satisfies Vdot <= -lambda V + gamma ||w||^2 on D x W when

    [[A'P + PA + lambda P + 2 tau L^2 I, P E,                       P     ],
     [E'P,                              (2 tau L_w^2 - gamma) I,    0     ],
     [P,                                0,                          -tau I]]  <= 0,

    P - rho C'C >= 0,  rho = 1

(the quadratic form of (z, w, phi) is Vdot + lambda V - gamma ||w||^2 plus tau times the
non-negative sector slack). Linear in (P, gamma, tau) for a fixed lambda, so it is solved
in the P form with lambda a cvxpy Parameter; only :func:`check_joint_sector_solution`, in
exact rationals, turns an answer into a condition.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from romsynth import exact
from romsynth.synthesis.lmi import ETA, LmiAnswer, LmiCheck, _solver_order, check_solution

__all__ = ["JointSectorProgram", "JointSectorCheck", "check_joint_sector_solution"]

_OPTIONS = {"SCS": {"max_iters": 5000}}


@dataclass(frozen=True)
class JointSectorCheck(LmiCheck):
    """The exact check of the joint sector LMI, with the multiplier and both sector bounds."""

    tau: Fraction = Fraction(0)
    sector: Fraction = Fraction(0)
    sector_w: Fraction = Fraction(0)


class JointSectorProgram:
    """The program of the module docstring, compiled once; :meth:`solve` re-solves at lambda."""

    def __init__(self, A, E, C, L: float, L_w: float, solver: str = "clarabel"):
        import cvxpy as cp

        self._cp = cp
        self.sector, self.sector_w = float(L), float(L_w)
        self.exact_data = (A, E, C)
        A_, E_, C_ = (np.array(m, dtype=float) for m in (A, E, C))
        p, q = A_.shape[0], E_.shape[1]
        self.P = cp.Variable((p, p), symmetric=True)
        self.gamma = cp.Variable(nonneg=True)
        self.tau = cp.Variable(nonneg=True)
        self.decay = cp.Parameter(nonneg=True)
        P, I = self.P, np.eye(p)
        top = A_.T @ P + P @ A_ + self.decay * P + 2 * self.sector**2 * self.tau * I
        middle = (2 * self.sector_w**2 * self.tau - self.gamma) * np.eye(q)
        zq = np.zeros((q, p))
        M = cp.bmat([[top, P @ E_, P], [E_.T @ P, middle, zq], [P, zq.T, -self.tau * I]])
        n = M.shape[0]
        constraints = [
            (M + M.T) / 2 << -ETA * np.eye(n),
            P - C_.T @ C_ >> ETA * I,
        ]
        self.problem = cp.Problem(cp.Minimize(self.gamma), constraints)
        self.solver_names = _solver_order(solver)

    def solve(self, decay: float, names: list[str] | None = None) -> LmiAnswer:
        """Solve at ``decay`` with the configured solvers in turn (advice, not proof)."""
        self.decay.value = float(decay)
        last = "not run"
        for name in names or self.solver_names:
            start = time.perf_counter()
            try:
                self.problem.solve(solver=name, **_OPTIONS.get(name, {}))
            except self._cp.error.SolverError as exc:
                last = f"{name}: solver error ({exc})"
                continue
            status, seconds = self.problem.status, time.perf_counter() - start
            values = (self.P.value, self.gamma.value, self.tau.value)
            finite = all(v is not None and np.all(np.isfinite(v)) for v in values)
            if status in ("optimal", "optimal_inaccurate") and finite:
                P = np.array(self.P.value)
                return LmiAnswer(
                    decay,
                    float(self.gamma.value),
                    (P + P.T) / 2,
                    name,
                    status,
                    seconds,
                    tau=float(self.tau.value),
                )
            if status in ("infeasible", "infeasible_inaccurate"):
                return LmiAnswer(decay, None, None, name, status, seconds)
            last = f"{name}: {status}"
        return LmiAnswer(decay, None, None, self.solver_names[-1], last, 0.0)

    def solve_checked(self, decay: float) -> tuple[LmiAnswer, JointSectorCheck | None]:
        """Solve and check exactly; the next solver is tried when an answer fails the check."""
        answer, check = None, None
        for name in self.solver_names:
            answer = self.solve(decay, [name])
            if not answer.found:
                if answer.status.startswith("infeasible"):
                    return answer, None
                continue
            check = check_joint_sector_solution(
                answer, *self.exact_data, self.sector, self.sector_w
            )
            if check.holds:
                return answer, check
        return answer, check


def check_joint_sector_solution(
    answer: LmiAnswer, A, E, C, L: float, L_w: float, gamma_slack: float = 1e-6
) -> JointSectorCheck:
    """Rebuild the joint sector LMI in exact rationals from the answer and prove it."""
    base = check_solution(answer, A, E, C, gamma_slack)
    P, lam, gamma = base.P, base.decay, base.gamma
    p = len(P)
    tau = exact.to_fraction(answer.tau)
    Lq, Lw = exact.to_fraction(float(L)), exact.to_fraction(float(L_w))
    A_ = exact.to_rational_matrix(A)
    E_ = exact.to_rational_matrix(E)
    q = len(E_[0])
    top = exact.add(
        exact.add(exact.matmul(exact.transpose(A_), P), exact.matmul(P, A_)),
        exact.add(exact.scale(lam, P), exact.scale(2 * tau * Lq * Lq, exact.identity(p))),
    )
    PE = exact.matmul(P, E_)
    zero = [[Fraction(0)] * p for _ in range(q)]
    middle = exact.scale(2 * tau * Lw * Lw - gamma, exact.identity(q))
    M = exact.block(
        [
            [top, PE, P],
            [exact.transpose(PE), middle, zero],
            [P, exact.transpose(zero), exact.scale(-tau, exact.identity(p))],
        ]
    )
    lyap2 = exact.prove_negative_semidefinite_with_margin(exact.symmetrize(M))
    return JointSectorCheck(lam, gamma, base.rho, P, lyap2, base.lyap1, tau, Lq, Lw)

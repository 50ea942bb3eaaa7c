"""The joint sector LMI: a remainder bounded by ||phi|| <= L ||z|| + L_w ||w||
(docs/method.md, section 3).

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

from romsynth.core import enclosed, exact
from romsynth.routes.lmi import (
    ETA,
    LmiAnswer,
    LmiCheck,
    _solver_order,
    check_solution,
    decay_block,
    exact_data,
    prove_negative,
    scaled_identity,
)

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
    A_, E_, _ = exact_data(A, E, C)
    q = len(E_.mid[0])
    top = decay_block(A_, P, exact.add(exact.scale(lam, P), scaled_identity(p, 2 * tau * Lq * Lq)))
    Pm = enclosed.point(P)
    PE = Pm @ E_
    zero = enclosed.point([[Fraction(0)] * p for _ in range(q)])
    middle = enclosed.point(scaled_identity(q, 2 * tau * Lw * Lw - gamma))
    M = enclosed.block(
        [
            [top, PE, Pm],
            [PE.T, middle, zero],
            [Pm, zero.T, enclosed.point(scaled_identity(p, -tau))],
        ]
    )
    lyap2 = prove_negative(M)
    return JointSectorCheck(lam, gamma, base.rho, P, lyap2, base.lyap1, tau, Lq, Lw)


# ------------------------------------------------------------------------- row-wise sectors
@dataclass(frozen=True)
class RowSectorCheck(LmiCheck):
    """The exact check of the row-wise sector LMI: the multipliers and the bounds used."""

    taus: tuple[Fraction, ...] = ()
    Lz: tuple[tuple[Fraction, ...], ...] = ()
    Lw: tuple[tuple[Fraction, ...], ...] = ()


def row_weights(Lz, Lw) -> tuple[list[list[float]], list[list[float]]]:
    """m_i L_ij^2: phi_i^2 <= (sum_j L_ij |zeta_j|)^2 <= m_i sum_j L_ij^2 zeta_j^2 (Cauchy-
    Schwarz; m_i the number of non-zero bounds in row i)."""
    out_z, out_w = [], []
    for rz, rw in zip(Lz, Lw, strict=True):
        m = sum(1 for v in list(rz) + list(rw) if v != 0)
        out_z.append([m * v * v for v in rz])
        out_w.append([m * v * v for v in rw])
    return out_z, out_w


@dataclass(frozen=True)
class RowAnswer(LmiAnswer):
    """An answer of the row-wise program: also the multipliers tau_i."""

    taus: tuple[float, ...] = ()


class RowSectorProgram:
    """|phi_i| <= sum_j L_ij |z_j| + sum_k Lw_ik |w_k|, one multiplier tau_i per row:

    [[A'P + PA + lambda P + Dz, P E, P], [E'P, Dw - gamma I, 0], [P, 0, -diag(tau)]] <= 0,
    Dz = diag_j(sum_i tau_i m_i L_ij^2), Dw = diag_k(sum_i tau_i m_i Lw_ik^2), P >= C'C.
    """

    def __init__(self, A, E, C, Lz, Lw, solver: str = "clarabel"):
        import cvxpy as cp

        self._cp = cp
        self.exact_data = (A, E, C)
        self.Lz = [[float(v) for v in row] for row in Lz]
        self.Lw = [[float(v) for v in row] for row in Lw]
        A_, E_, C_ = (np.array(m, dtype=float) for m in (A, E, C))
        p = A_.shape[0]
        q = E_.shape[1] if E_.size else 0
        Wz, Ww = row_weights(self.Lz, self.Lw if q else [[] for _ in self.Lz])
        self.P = cp.Variable((p, p), symmetric=True)
        self.gamma = cp.Variable(nonneg=True)
        self.tau = cp.Variable(p, nonneg=True)
        self.decay = cp.Parameter(nonneg=True)
        P = self.P
        Dz = cp.diag(np.array(Wz).T @ self.tau)
        top = A_.T @ P + P @ A_ + self.decay * P + Dz
        if q:
            Dw = cp.diag(np.array(Ww).T @ self.tau) if any(any(r) for r in Ww) else 0
            zq = np.zeros((q, p))
            M = cp.bmat(
                [
                    [top, P @ E_, P],
                    [E_.T @ P, Dw - self.gamma * np.eye(q), zq],
                    [P, zq.T, -cp.diag(self.tau)],
                ]
            )
        else:
            M = cp.bmat([[top, P], [P, -cp.diag(self.tau)]])
        n = M.shape[0]
        constraints = [(M + M.T) / 2 << -ETA * np.eye(n), P - C_.T @ C_ >> ETA * np.eye(p)]
        objective = cp.Minimize(self.gamma) if q else cp.Minimize(cp.trace(P))
        self.problem = cp.Problem(objective, constraints)
        self.solver_names = _solver_order(solver)
        self.with_disturbance = q > 0

    def solve(self, decay: float, names: list[str] | None = None) -> LmiAnswer:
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
            values = (self.P.value, self.tau.value)
            if self.with_disturbance:
                values += (self.gamma.value,)
            finite = all(v is not None and np.all(np.isfinite(v)) for v in values)
            if status in ("optimal", "optimal_inaccurate") and finite:
                P = np.array(self.P.value)
                gamma = float(self.gamma.value) if self.with_disturbance else 0.0
                taus = tuple(float(t) for t in self.tau.value)
                return RowAnswer(decay, gamma, (P + P.T) / 2, name, status, seconds, taus=taus)
            if status in ("infeasible", "infeasible_inaccurate"):
                return LmiAnswer(decay, None, None, name, status, seconds)
            last = f"{name}: {status}"
        return LmiAnswer(decay, None, None, self.solver_names[-1], last, 0.0)

    def solve_checked(self, decay: float):
        answer, check = None, None
        for name in self.solver_names:
            answer = self.solve(decay, [name])
            if not answer.found:
                if answer.status.startswith("infeasible"):
                    return answer, None
                continue
            check = check_row_sector_solution(
                answer, *self.exact_data, self.Lz, self.Lw, answer.taus
            )
            if check.holds:
                return answer, check
        return answer, check


def check_row_sector_solution(
    answer: LmiAnswer, A, E, C, Lz, Lw, taus, gamma_slack: float = 1e-6
) -> RowSectorCheck:
    """Rebuild the row-wise sector LMI in exact rationals and prove it (module docstring)."""
    base = check_solution(answer, A, E, C, gamma_slack)
    P, lam, gamma = base.P, base.decay, base.gamma
    p = len(P)
    tau = [max(exact.to_fraction(float(t)), Fraction(0)) for t in taus]
    Lzq = [[exact.to_fraction(float(v)) for v in row] for row in Lz]
    A_, E_, _ = exact_data(A, E, C)
    q = len(E_.mid[0]) if E_ is not None else 0
    Lwq = [[exact.to_fraction(float(v)) for v in row] for row in Lw] if q else [[]] * p
    Wz, Ww = row_weights(Lzq, Lwq)
    extra = exact.scale(lam, P)
    for j in range(p):
        extra[j][j] += sum((tau[i] * Wz[i][j] for i in range(p)), Fraction(0))
    top = decay_block(A_, P, extra)
    Pm = enclosed.point(P)
    corner = enclosed.point(
        [[-tau[i] if i == j else Fraction(0) for j in range(p)] for i in range(p)]
    )
    if q:
        PE = Pm @ E_
        middle = scaled_identity(q, -gamma)
        for k in range(q):
            # a row without w entries (phi independent of w, E w still present) adds nothing
            middle[k][k] += sum(
                (tau[i] * Ww[i][k] for i in range(p) if k < len(Ww[i])), Fraction(0)
            )
        zero = enclosed.point([[Fraction(0)] * p for _ in range(q)])
        M = enclosed.block(
            [[top, PE, Pm], [PE.T, enclosed.point(middle), zero], [Pm, zero.T, corner]]
        )
    else:
        M = enclosed.block([[top, Pm], [Pm, corner]])
    lyap2 = prove_negative(M)
    return RowSectorCheck(
        lam,
        gamma,
        base.rho,
        P,
        lyap2,
        base.lyap1,
        tuple(tau),
        tuple(tuple(r) for r in Lzq),
        tuple(tuple(r) for r in Lwq),
    )

"""Interface synthesis: build the tracking controller k when the problem declares none.

Definition 1 pairs a simulation function V with an interface k. For users without a
tracking controller, ``interface: {synthesize: ...}`` builds one (Girard and Pappas do
this for linear systems):

- ``feedback_linearization``: for a control-affine FOM xdot = F0(x) + G(x) u whose
  control projection psi has relative degree one (L_G psi of full row rank),
  u = (L_G psi)^+ (-L_F0 psi + r_ff - K (psi - r)), so that psidot = r_ff - K (psi - r)
  exactly (the computed-torque law for fully actuated robots);
- ``lqr``: python-control's LQR on the open-loop error dynamics zdot = A z + B u + ...,
  u = -K_lqr z + F r_ff;
- ``lmi``: the joint state-feedback program in Q = P^-1 and Y = K Q,
  [[A Q + Q A' + B Y + Y'B' + lambda Q, E], [E', -gamma I]] <= 0, Q >= I and the
  effort bound [[u_max^2 I, Y], [Y', Q]] >= 0 (||K z|| <= u_max on {z'Pz <= 1}); the
  largest decay rate by bisection, or the smallest gamma at a given decay rate. The
  normalisation Q >= I makes the effort bound imply ||K||_2 <= u_max.

The gains are rounded to exact rationals, so the synthesized interface is an ordinary
interface expression: certify then builds V for it with the LMI route and checks it
exactly like a declared one. A method that cannot apply says why and what would fix it.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

from romsynth.model.error_dynamics import RouteRefusal, open_loop_error_dynamics
from romsynth.model.symbolic import derive_model
from romsynth.spec.problem import Problem

__all__ = ["SynthesizedInterface", "SynthesisRefusal", "synthesize_interface", "with_interface"]

Matrix = sp.ImmutableMatrix
_DENOMINATOR = 10**6


class SynthesisRefusal(RouteRefusal):
    """The requested synthesis method does not apply (exit code 1), with the fix."""


@dataclass(frozen=True)
class SynthesizedInterface:
    """The problem with its interface filled in, and what was synthesized."""

    problem: Problem
    method: str
    control: Matrix
    gains: dict[str, Matrix]
    notes: tuple[str, ...] = ()

    def record(self) -> dict[str, object]:
        """For the certificate: the method, the expressions and the exact gains."""
        return {
            "method": self.method,
            "control": [sp.sstr(e) for e in self.control],
            "gains": {
                k: [[sp.sstr(v) for v in row] for row in m.tolist()] for k, m in self.gains.items()
            },
            "notes": list(self.notes),
        }


def synthesize_interface(problem: Problem) -> SynthesizedInterface | None:
    """Synthesize the interface when the problem asks for it; None otherwise."""
    request = problem.interface.synthesis
    if request is None:
        return None
    builder = {
        "feedback_linearization": _feedback_linearization,
        "lqr": _lqr,
        "lmi": _lmi,
    }[request.method]
    control, gains, notes = builder(problem)
    control = Matrix([sp.expand(e) for e in control])
    interface = dataclasses.replace(problem.interface, control=control)
    return SynthesizedInterface(
        dataclasses.replace(problem, interface=interface), request.method, control, gains, notes
    )


def with_interface(problem: Problem) -> Problem:
    """The problem with its interface synthesized when it asks for that, else itself.

    A certify run synthesizes once and passes the result on (``run.context.problem``);
    this is for the commands that start from a problem file without a run.
    """
    synthesized = synthesize_interface(problem)
    return problem if synthesized is None else synthesized.problem


def _rational(value: float) -> sp.Rational:
    frac = Fraction(float(value)).limit_denominator(_DENOMINATOR)
    return sp.Rational(frac.numerator, frac.denominator)


def _rational_matrix(m: np.ndarray) -> Matrix:
    return Matrix([[_rational(v) for v in row] for row in np.atleast_2d(m)])


# ----------------------------------------------------------- feedback linearization
def _feedback_linearization(problem: Problem):
    x, u = problem.fom.states, problem.fom.inputs
    F = problem.fom.dynamics
    G = F.jacobian(u)
    if any(e.free_symbols & set(u) for e in G):
        raise SynthesisRefusal(
            "feedback_linearization needs a control-affine FOM (F linear in u); "
            "use a declared interface"
        )
    F0 = Matrix(F.subs({s: 0 for s in u}))
    psi = problem.rom.control_projection
    dpsi = psi.jacobian(x)
    LF = Matrix((dpsi * F0).applyfunc(sp.simplify))
    LG = Matrix((dpsi * G).applyfunc(sp.simplify))
    m, M = LG.shape
    if LG.is_zero_matrix:
        raise SynthesisRefusal(
            "psi(x) has relative degree above one (L_G psi = 0: the input does not reach "
            "psidot directly); feedback_linearization of psi does not apply. A dynamic "
            "extension, or the lqr / lmi methods on declared error coordinates, would fix it"
        )
    gram = Matrix((LG * LG.T).applyfunc(sp.simplify))
    det = sp.factor(sp.simplify(gram.det()))
    if det == 0:
        raise SynthesisRefusal(f"L_G psi = {LG.tolist()} never has full row rank {m}")
    _check_nonsingular_at_start(problem, det)
    if M == m:
        inverse = Matrix(LG.inv().applyfunc(sp.simplify))
    else:
        inverse = Matrix((LG.T * gram.inv()).applyfunc(sp.simplify))
    K = problem.interface.synthesis.gain
    r = Matrix(problem.interface.reference)
    ff = problem.interface.feedforward
    feed = Matrix(ff) if ff else sp.zeros(m, 1)
    control = Matrix((inverse * (-LF + feed - K * (psi - r))).applyfunc(sp.simplify))
    notes = [
        f"L_G psi is singular where {sp.sstr(det)} = 0"
        if det.free_symbols
        else "L_G psi has full row rank everywhere"
    ]
    if not ff:
        notes.append("no feed-forward names declared: w = rdot is not cancelled")
    return control, {"K": Matrix(K), "L_G_psi": LG}, tuple(notes)


def _check_nonsingular_at_start(problem: Problem, det: sp.Expr) -> None:
    if problem.start.point is None or not det.free_symbols:
        return
    at = det.subs(dict(zip(problem.fom.states, problem.start.point, strict=True)))
    if at == 0:
        raise SynthesisRefusal(
            f"L_G psi is singular at the start state (det(L_G psi L_G psi') = {sp.sstr(det)} "
            "vanishes there): move the start or use another interface"
        )


# ------------------------------------------------------------------------ lqr / lmi
def _open_loop(problem: Problem):
    model = derive_model(problem)
    try:
        return open_loop_error_dynamics(model)
    except RouteRefusal as exc:
        raise SynthesisRefusal(f"the error dynamics with u free are not linear: {exc}") from None


def _feedforward(problem: Problem, dyn) -> tuple[Matrix, str | None]:
    """F with B F = -E_rdot (so that r_ff cancels rdot up to J_kappa d), when solvable."""
    ff = problem.interface.feedforward
    zero = sp.zeros(len(problem.fom.inputs), len(problem.interface.reference))
    if not ff:
        return Matrix(zero), "no feed-forward names declared: w = rdot"
    B, E = sp.Matrix(dyn.B), sp.Matrix(dyn.E_rdot)
    try:
        sol, params = B.gauss_jordan_solve(-E)
    except ValueError:
        return Matrix(zero), "B F = -E_rdot has no solution (relative degree above one): w = rdot"
    sol = sol.subs({t: 0 for t in params})
    return Matrix(sol), None


def _control_law(problem: Problem, dyn, K: Matrix, F: Matrix) -> Matrix:
    z = Matrix(dyn.expressions)
    ff = problem.interface.feedforward
    feed = F * Matrix(ff) if ff else sp.zeros(len(problem.fom.inputs), 1)
    return Matrix(K * z + feed)


def _lqr(problem: Problem):
    import control

    request = problem.interface.synthesis
    dyn = _open_loop(problem)
    p, M = dyn.A.shape[0], dyn.B.shape[1]
    Qw = _weight(request.state_weight, p, "state_weight")
    Rw = _weight(request.input_weight, M, "input_weight")
    A, B = np.array(dyn.A, dtype=float), np.array(dyn.B, dtype=float)
    try:
        gain, _, _ = control.lqr(A, B, Qw, Rw)
    except Exception as exc:  # python-control raises several types for unstabilisable pairs
        raise SynthesisRefusal(f"LQR failed on the error dynamics: {exc}") from None
    K = _rational_matrix(-np.asarray(gain))
    F, note = _feedforward(problem, dyn)
    notes = (f"LQR with Q = {Qw.tolist()}, R = {Rw.tolist()}",) + ((note,) if note else ())
    return _control_law(problem, dyn, K, F), {"K": K, "F": F}, notes


def _weight(value: Matrix | None, size: int, name: str) -> np.ndarray:
    if value is None:
        return np.eye(size)
    m = np.array(value, dtype=float)
    if m.shape == (1, 1):
        return m[0, 0] * np.eye(size)
    if m.shape != (size, size):
        raise SynthesisRefusal(f"{name} must be {size}x{size}, got {m.shape[0]}x{m.shape[1]}")
    return m


@dataclass(frozen=True)
class JointAnswer:
    """One solve of the joint state-feedback program."""

    decay: float
    gamma: float | None
    K: np.ndarray | None
    Q: np.ndarray | None
    status: str


def joint_program(A, B, E, max_effort: float, fixed_gain: np.ndarray | None = None):
    """The joint program in Q, Y at a trial decay rate, compiled once (cvxpy Parameters).

    Normalisation Q >= I: the ellipsoid {V <= 1} contains the unit ball of z, so the
    effort bound [[u_max^2 I, Y], [Y', Q]] >= 0 (||K z|| <= u_max on {V <= 1}) implies
    ||K||_2 <= u_max: the stated convex gain bound. With ``fixed_gain`` the gain is not a
    variable (Y = K Q): the same program evaluates a given K, for comparison.
    """
    import cvxpy as cp

    A, B, E = (np.array(m, dtype=float) for m in (A, B, E))
    p, M = B.shape
    q = E.shape[1]
    Q = cp.Variable((p, p), symmetric=True)
    Y = cp.Variable((M, p)) if fixed_gain is None else np.asarray(fixed_gain, float) @ Q
    gamma = cp.Variable(nonneg=True)
    decay = cp.Parameter(nonneg=True)
    eta = 1e-7
    top = A @ Q + Q @ A.T + B @ Y + Y.T @ B.T + decay * Q
    LMI = cp.bmat([[top, E], [E.T, -gamma * np.eye(q)]]) if q else top
    n = LMI.shape[0]
    effort = cp.bmat([[max_effort**2 * np.eye(M), Y], [Y.T, Q]])
    constraints = [
        (LMI + LMI.T) / 2 << -eta * np.eye(n),
        Q >> np.eye(p),
        (effort + effort.T) / 2 >> 0,
    ]
    problem = cp.Problem(cp.Minimize(gamma), constraints)

    def solve(rate: float) -> JointAnswer:
        decay.value = float(rate)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                problem.solve(solver=cp.CLARABEL)
            except cp.error.SolverError as exc:
                return JointAnswer(rate, None, None, None, f"solver error: {exc}")
        if problem.status not in ("optimal", "optimal_inaccurate") or Q.value is None:
            return JointAnswer(rate, None, None, None, problem.status)
        Qv = (Q.value + Q.value.T) / 2
        Yv = Y.value if fixed_gain is None else np.asarray(fixed_gain, float) @ Qv
        K = Yv @ np.linalg.inv(Qv)
        return JointAnswer(rate, float(gamma.value), K, Qv, problem.status)

    return solve


def _lmi(problem: Problem):
    request = problem.interface.synthesis
    dyn = _open_loop(problem)
    F, note = _feedforward(problem, dyn)
    # the disturbance left after the feed-forward: E_rdot (rdot - r_ff) or E_rdot rdot
    E = np.array(dyn.E_rdot, dtype=float)
    solve = joint_program(dyn.A, dyn.B, E, float(request.max_effort))
    if request.decay is not None:
        answer = solve(float(request.decay))
        if answer.K is None:
            raise SynthesisRefusal(
                f"no gain reaches decay {float(request.decay):.6g} with effort <= "
                f"{float(request.max_effort):.6g} ({answer.status}): lower the decay or allow "
                "more effort"
            )
        target = f"smallest gamma = {answer.gamma:.6g} at decay {float(request.decay):.6g}"
    else:
        answer = _bisect_decay(solve)
        target = f"largest decay {answer.decay:.6g} with gamma = {answer.gamma:.6g}"
    K = _rational_matrix(answer.K)
    notes = (f"joint LMI: {target}, effort <= {float(request.max_effort):.6g} on {{V <= 1}}",)
    notes += (note,) if note else ()
    return _control_law(problem, dyn, K, F), {"K": K, "F": F}, notes


def _bisect_decay(solve, low: float = 0.0, high: float = 1.0, steps: int = 40) -> JointAnswer:
    best = solve(1e-6)
    if best.K is None:
        raise SynthesisRefusal(
            f"no stabilising gain within the effort bound ({best.status}): allow more effort"
        )
    while True:  # grow the bracket until infeasible
        trial = solve(high)
        if trial.K is None or high > 1e6:
            break
        best, low, high = trial, high, high * 2
    for _ in range(steps):
        mid = (low + high) / 2
        trial = solve(mid)
        if trial.K is not None:
            best, low = trial, mid
        else:
            high = mid
        if high - low < 1e-4 * max(high, 1.0):
            break
    return best

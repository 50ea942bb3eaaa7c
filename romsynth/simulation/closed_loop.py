"""Closed-loop simulation of FOM + interface + ROM filter + kappa_d (certification doc, sec. 6).

The closed loop xdot = F(x, k(x, r, r_ff)) with r = kappa(pi(x)) and
r_ff = J_kappa(pi(x)) (f(pi(x)) + g(pi(x)) psi(x)) is compiled once into a casadi Function
(the filter's numerically guarded form, its Jacobian by casadi's AD), so the right-hand
side is not per-step sympy. Integration is scipy's ``solve_ivp`` (DOP853) with events;
the monitors h(pi(x)), ||psi(x) - kappa(pi(x))||, and with a certificate V(x) and
B(x) = h - V/mu, are evaluated on the dense output and their extremes refined by local
minimisation. A run that leaves the workspace Y stops there (outside the guarantee's
scope). A black-box interface is any Python callable ``k(x, r, r_ff) -> u``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from romsynth.filters.rom import RomFilter, _matrix_to_casadi, _to_casadi
from romsynth.spec.problem import Problem

__all__ = [
    "ClosedLoop",
    "Monitor",
    "Trajectory",
    "build_closed_loop",
    "simulate",
    "certificate_monitor",
]

BlackBox = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Monitor:
    """V(x) = T(x, r)' P T(x, r) (or a polynomial V(z), SOS route) and B = h - V/mu."""

    P: np.ndarray
    T: ca.Function  # (x, r) -> z
    beta: float
    mu: float
    c: float
    V_poly: tuple[np.ndarray, np.ndarray] | None = None  # (exponents k x p, coefficients k)

    def values(self, Z: np.ndarray) -> np.ndarray:
        """V at the rows of Z (samples x p)."""
        if self.V_poly is None:
            return np.einsum("ij,jk,ik->i", Z, self.P, Z)
        return polynomial_values(self.V_poly, Z)


def polynomial_values(poly: tuple[np.ndarray, np.ndarray], Z: np.ndarray) -> np.ndarray:
    """sum_k c_k prod_i z_i^(e_ki) at the rows of Z."""
    exponents, coefficients = poly
    Z = np.atleast_2d(np.asarray(Z, float))
    return np.prod(Z[:, None, :] ** exponents[None, :, :], axis=2) @ coefficients


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """The compiled closed loop and its monitors."""

    problem: Problem
    rom_filter: RomFilter
    rhs: ca.Function  # x -> xdot
    signals: ca.Function  # x -> (h, y, tracking error, r)
    black_box: BlackBox | None = None
    command: ca.Function | None = None  # x -> (r, r_ff), for a black-box interface

    def xdot(self, x: np.ndarray) -> np.ndarray:
        if self.black_box is None:
            return np.asarray(self.rhs(x)).ravel()
        r, r_ff = (np.asarray(v).ravel() for v in self.command(x))
        u = np.asarray(self.black_box(np.asarray(x, float), r, r_ff), float).ravel()
        return np.asarray(self.rhs(np.concatenate([x, u]))).ravel()


@dataclass(frozen=True)
class Trajectory:
    """One simulated run: samples and the extremes of the monitors."""

    t: np.ndarray
    x: np.ndarray  # (len(t), N)
    h: np.ndarray
    tracking_error: np.ndarray
    min_h: float
    min_h_time: float
    max_tracking_error: float
    left_workspace: bool
    end_time: float
    V: np.ndarray | None = None
    B: np.ndarray | None = None
    max_V: float | None = None
    min_B: float | None = None
    seconds: float = 0.0
    extra: dict[str, float] = field(default_factory=dict)


def build_closed_loop(
    problem: Problem, rom_filter: RomFilter, black_box: BlackBox | None = None
) -> ClosedLoop:
    """Compile the closed loop of a problem (declared or synthesized interface, or a callable)."""
    x = ca.SX.sym("x", len(problem.fom.states))
    xs = {s: x[i] for i, s in enumerate(problem.fom.states)}
    memo: dict = {}
    y = _matrix_to_casadi(problem.rom.state_projection, xs, memo)
    psi = _matrix_to_casadi(problem.rom.control_projection, xs, memo)
    ysym = ca.SX.sym("y", len(problem.rom.states))
    kappa = rom_filter.function(ysym)
    kap_jac = ca.Function("kj", [ysym], [kappa, ca.jacobian(kappa, ysym)])
    r, J = kap_jac(y)
    ys = {s: y[i] for i, s in enumerate(problem.rom.states)}
    f = _matrix_to_casadi(problem.rom.drift, ys, {})
    g = _matrix_to_casadi(problem.rom.actuation, ys, {})
    r_ff = ca.mtimes(J, f + ca.mtimes(g, psi))
    h = _to_casadi(rom_filter.h, ys, {})
    err = ca.norm_2(psi - r)
    signals = ca.Function("signals", [x], [h, y, err, r])
    if black_box is not None:
        u = ca.SX.sym("u", len(problem.fom.inputs))
        sub = dict(xs)
        sub.update({s: u[i] for i, s in enumerate(problem.fom.inputs)})
        xdot = _matrix_to_casadi(problem.fom.dynamics, sub, {})
        rhs = ca.Function("rhs", [ca.vertcat(x, u)], [xdot])
        command = ca.Function("command", [x], [r, r_ff])
        return ClosedLoop(problem, rom_filter, rhs, signals, black_box, command)
    control = problem.interface.control
    if control is None:
        raise ValueError("the interface is a black box: pass the callable")
    sub = dict(xs)
    sub.update({s: r[i] for i, s in enumerate(problem.interface.reference)})
    for i, s in enumerate(problem.interface.feedforward or ()):
        sub[s] = r_ff[i]
    u = _matrix_to_casadi(control, sub, {})
    sub_u = dict(xs)
    sub_u.update({s: u[i] for i, s in enumerate(problem.fom.inputs)})
    xdot = _matrix_to_casadi(problem.fom.dynamics, sub_u, {})
    return ClosedLoop(problem, rom_filter, ca.Function("rhs", [x], [xdot]), signals)


def certificate_monitor(
    problem: Problem,
    expressions: tuple[sp.Expr, ...],
    P: np.ndarray,
    beta: float,
    mu: float,
    c: float,
    V_poly: tuple[np.ndarray, np.ndarray] | None = None,
) -> Monitor:
    """The monitor of a certificate: z = T(x, r) with the certificate's V (P, or the SOS
    route's polynomial), beta, mu, c."""
    x = ca.SX.sym("x", len(problem.fom.states))
    r = ca.SX.sym("r", len(problem.interface.reference))
    sub = {s: x[i] for i, s in enumerate(problem.fom.states)}
    sub.update({s: r[i] for i, s in enumerate(problem.interface.reference)})
    z = _matrix_to_casadi(sp.Matrix(expressions), sub, {})
    return Monitor(np.asarray(P, float), ca.Function("T", [x, r], [z]), beta, mu, c, V_poly)


def _in_workspace(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    ws = problem.certificate.workspace
    return np.array([float(v) for v in ws.lower]), np.array([float(v) for v in ws.upper])


def simulate(
    loop: ClosedLoop,
    x0: np.ndarray,
    horizon: float,
    *,
    monitor: Monitor | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-11,
    samples: int = 2001,
) -> Trajectory:
    """Integrate the closed loop from ``x0`` for ``horizon`` seconds (stops on leaving Y)."""
    start = time.perf_counter()
    sol = _integrate(loop, x0, horizon, rtol, atol)
    end = float(sol.t[-1])
    left = bool(sol.t_events[0].size) and end < horizon
    t = np.linspace(0.0, end, samples)
    X = sol.sol(t).T
    batch = loop.signals.map(len(t))(X.T)  # every sample in one compiled call
    h = np.asarray(batch[0]).ravel()
    err = np.asarray(batch[2]).ravel()
    refs = np.asarray(batch[3]).T
    k = int(np.argmin(h))
    min_h, min_t = _refine(lambda tt: float(loop.signals(sol.sol(tt))[0]), t, k, h[k])
    traj = dict(
        t=t,
        x=X,
        h=h,
        tracking_error=err,
        min_h=min_h,
        min_h_time=min_t,
        max_tracking_error=float(np.max(err)),
        left_workspace=left,
        end_time=end,
    )
    if monitor is not None:
        traj.update(_monitored(loop, monitor, sol, t, X, h, refs))
    return Trajectory(**traj, seconds=time.perf_counter() - start)


def _integrate(loop: ClosedLoop, x0: np.ndarray, horizon: float, rtol: float, atol: float):
    """solve_ivp (DOP853, dense output) of the closed loop, ended on leaving the box Y."""
    lo, hi = _in_workspace(loop.problem)

    def rhs(_t: float, state: np.ndarray) -> np.ndarray:
        return loop.xdot(state)

    def leave(_t: float, state: np.ndarray) -> float:
        y = np.asarray(loop.signals(state)[1]).ravel()
        return float(np.min(np.concatenate([y - lo, hi - y])))

    leave.terminal = True
    leave.direction = -1
    return solve_ivp(
        rhs,
        (0.0, horizon),
        np.asarray(x0, float),
        method="DOP853",
        rtol=rtol,
        atol=atol,
        dense_output=True,
        events=leave,
    )


def _monitored(
    loop: ClosedLoop,
    monitor: Monitor,
    sol,
    t: np.ndarray,
    X: np.ndarray,
    h: np.ndarray,
    refs: np.ndarray,
) -> dict:
    """V and B along the samples, with the refined max V and min B between them."""
    V, B = _certificate_signals(monitor, X, h, refs)
    j = int(np.argmax(V))
    max_v, _ = _refine(lambda tt: -_V_at(loop, monitor, sol.sol(tt)), t, j, -V[j])
    i = int(np.argmin(B))
    min_b, _ = _refine(
        lambda tt: (
            float(loop.signals(sol.sol(tt))[0]) - _V_at(loop, monitor, sol.sol(tt)) / monitor.mu
        ),
        t,
        i,
        B[i],
    )
    return dict(V=V, B=B, max_V=-max_v, min_B=min_b)


def _V_at(loop: ClosedLoop, monitor: Monitor, state: np.ndarray) -> float:
    r = np.asarray(loop.signals(state)[3]).ravel()
    z = np.asarray(monitor.T(state, r)).ravel()
    return float(monitor.values(z[None, :])[0])


def _certificate_signals(monitor, X, h, refs) -> tuple[np.ndarray, np.ndarray]:
    Z = np.asarray(monitor.T.map(len(X))(X.T, refs.T)).T  # (samples, p)
    V = monitor.values(Z)
    return V, h - V / monitor.mu


def _refine(
    func: Callable[[float], float], t: np.ndarray, k: int, value: float
) -> tuple[float, float]:
    """Refine a sampled minimum by bounded scalar minimisation between its neighbours."""
    a, b = t[max(k - 1, 0)], t[min(k + 1, len(t) - 1)]
    if b <= a:
        return float(value), float(t[k])
    res = minimize_scalar(func, bounds=(a, b), method="bounded", options={"xatol": 1e-10})
    if res.success and res.fun < value:
        return float(res.fun), float(res.x)
    return float(value), float(t[k])

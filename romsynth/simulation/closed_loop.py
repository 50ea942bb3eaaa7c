"""Closed-loop simulation of FOM + interface + ROM filter + kappa_d (docs/method.md, sec. 6).

The closed loop xdot = F(x, k(x, r, r_ff)) with r = kappa(pi(x)) and
r_ff = J_kappa(pi(x)) (f(pi(x)) + g(pi(x)) psi(x)) is compiled once into a casadi Function
(the filter's numerically guarded form, its Jacobian by casadi's AD), so the right-hand
side is not per-step sympy. Integration is scipy's ``solve_ivp`` (DOP853) with events;
the monitors h(pi(x)), ||psi(x) - kappa(pi(x))||, and with a certificate V(x) and
B(x) = h - V/mu, are evaluated on the dense output and their extremes refined by local
minimisation. A run that leaves the workspace Y stops there (outside the guarantee's
scope). A black-box interface is any Python callable ``k(x, r, r_ff) -> u``.

:func:`simulate_sampled` runs the same loop under zero-order hold at a sample time T: r,
r_ff and u are evaluated at t_k = k T and u is held over [t_k, t_{k+1}) while the FOM
F(x, u) is integrated (casadi CVODES over one period with u as a parameter, its output
grid a few points per period; CHUNK periods per compiled call for a declared interface).
"""

from __future__ import annotations

import functools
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
    "simulate_sampled",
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
    plant: ca.Function | None = None  # (x, u) -> F(x, u), the FOM alone
    control: ca.Function | None = None  # x -> k(x, kappa(pi(x)), r_ff), declared interface

    def xdot(self, x: np.ndarray) -> np.ndarray:
        """The closed-loop right-hand side at ``x`` (continuous-time)."""
        if self.black_box is None:
            return np.asarray(self.rhs(x)).ravel()
        r, r_ff = (np.asarray(v).ravel() for v in self.command(x))
        u = np.asarray(self.black_box(np.asarray(x, float), r, r_ff), float).ravel()
        return np.asarray(self.rhs(np.concatenate([x, u]))).ravel()

    def u(self, x: np.ndarray) -> np.ndarray:
        """The interface control u = k(x, kappa(pi(x)), r_ff) at ``x`` (what a sample holds)."""
        if self.black_box is None:
            return np.asarray(self.control(x)).ravel()
        r, r_ff = (np.asarray(v).ravel() for v in self.command(x))
        return np.asarray(self.black_box(np.asarray(x, float), r, r_ff), float).ravel()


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
    y: np.ndarray | None = None  # (len(t), n): pi(x(t)) at the samples


def build_closed_loop(
    problem: Problem, rom_filter: RomFilter, black_box: BlackBox | None = None
) -> ClosedLoop:
    """Compile the closed loop of a problem (declared or synthesized interface, or a callable).

    Parameters
    ----------
    problem, rom_filter
        The problem (its interface declared or synthesized) and its ROM filter kappa.
    black_box
        The trusted callable ``k(x, r, r_ff) -> u`` of a black-box interface.

    Returns
    -------
    ClosedLoop
        The continuous right-hand side, the monitors' signals, the plant F(x, u) and
        (declared interface) the control law x -> u that the zero-order hold samples.
    """
    x = ca.SX.sym("x", len(problem.fom.states))
    xs = {s: x[i] for i, s in enumerate(problem.fom.states)}
    r, r_ff, signals = _command(problem, rom_filter, x, xs)
    plant = _plant(problem, x, xs)
    if black_box is not None:
        u = ca.SX.sym("u", len(problem.fom.inputs))
        rhs = ca.Function("rhs", [ca.vertcat(x, u)], [plant(x, u)])
        command = ca.Function("command", [x], [r, r_ff])
        return ClosedLoop(problem, rom_filter, rhs, signals, black_box, command, plant)
    if problem.interface.control is None:
        raise ValueError("the interface is a black box: pass the callable")
    sub = dict(xs)
    sub.update({s: r[i] for i, s in enumerate(problem.interface.reference)})
    for i, s in enumerate(problem.interface.feedforward or ()):
        sub[s] = r_ff[i]
    u = _matrix_to_casadi(problem.interface.control, sub, {})
    rhs = ca.Function("rhs", [x], [plant(x, u)])
    control = ca.Function("control", [x], [u])
    return ClosedLoop(problem, rom_filter, rhs, signals, plant=plant, control=control)


def _command(problem: Problem, rom_filter: RomFilter, x, xs: dict) -> tuple:
    """r = kappa(pi(x)), r_ff = J_kappa(pi(x)) (f + g psi) and the signals Function
    x -> (h, y, tracking error, r)."""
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
    return r, r_ff, ca.Function("signals", [x], [h, y, err, r])


def _plant(problem: Problem, x, xs: dict) -> ca.Function:
    """The FOM F(x, u) as a casadi Function (x, u) -> xdot."""
    u = ca.SX.sym("u", len(problem.fom.inputs))
    sub = dict(xs)
    sub.update({s: u[i] for i, s in enumerate(problem.fom.inputs)})
    return ca.Function("plant", [x, u], [_matrix_to_casadi(problem.fom.dynamics, sub, {})])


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
        y=np.asarray(batch[1]).T,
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


# ------------------------------------------------------------------ zero-order hold
#: Periods integrated per compiled call of the sampled loop (declared interface).
CHUNK = 50


def simulate_sampled(
    loop: ClosedLoop,
    x0: np.ndarray,
    horizon: float,
    sample_time: float,
    *,
    monitor: Monitor | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-11,
) -> Trajectory:
    """The closed loop under zero-order hold: u = k(x, r, r_ff) held over each period.

    At t_k = k T the command r = kappa(pi(x(t_k))), its feedforward r_ff and the interface
    control u_k = k(x(t_k), r, r_ff) are evaluated once; the FOM xdot = F(x, u_k) is then
    integrated (casadi CVODES, ``rtol``/``atol``) over [t_k, t_{k+1}) with u_k held.

    Parameters
    ----------
    loop
        The compiled closed loop (:func:`build_closed_loop`).
    x0, horizon, sample_time
        The start, the seconds simulated and the period T (s).
    monitor
        The certificate's V and B, monitored like :func:`simulate` does.
    rtol, atol
        The integrator's tolerances.

    Returns
    -------
    Trajectory
        Samples on the integrator's output grid (``sub`` points per period, at least 4,
        spaced at most horizon/2000), with the monitors' extremes over that grid (no
        refinement between grid points); ``extra`` holds ``sample_time``, ``max_V_time``
        and ``min_B_time``. A run whose pi(x) leaves Y at a grid point stops at the last
        grid point inside.
    """
    begin = time.perf_counter()
    periods = max(1, int(np.ceil(horizon / sample_time - 1e-9)))
    sub = int(np.clip(np.ceil(sample_time * 2000 / horizon), 4, 50))
    held = _held_period(loop, float(sample_time), sub, rtol, atol)
    t, X = _held_run(loop, held, np.asarray(x0, float), periods, sample_time, sub)
    keep = t <= horizon * (1 + 1e-12)
    t, X = t[keep], X[keep]
    t, X, left = _inside(loop, t, X)
    traj = _sampled_trajectory(loop, monitor, t, X, left)
    traj["extra"]["sample_time"] = float(sample_time)
    return Trajectory(**traj, seconds=time.perf_counter() - begin)


@functools.lru_cache(maxsize=16)
def _held_period(loop: ClosedLoop, period: float, sub: int, rtol: float, atol: float):
    """(x_k, u) -> the states at ``sub`` equally spaced instants of (t_k, t_k + T], and for
    a declared interface the compiled chunk x_k -> (x at the ends of CHUNK periods, the
    grid states) with u = k(x_k) held (casadi mapaccum)."""
    n = loop.plant.size1_in(0)
    x, u = ca.SX.sym("x", n), ca.SX.sym("u", loop.plant.size1_in(1))
    grid = [period * (i + 1) / sub for i in range(sub)]
    opts = {"reltol": rtol, "abstol": atol, "max_num_steps": 100000}
    F = ca.integrator("zoh", "cvodes", {"x": x, "p": u, "ode": loop.plant(x, u)}, 0.0, grid, opts)
    xm = ca.MX.sym("x", n)
    um = ca.MX.sym("u", u.shape[0])
    one = ca.Function("held", [xm, um], [F(x0=xm, p=um)["xf"]])
    if loop.control is None:
        return one, None
    states = F(x0=xm, p=loop.control(xm))["xf"]
    step = ca.Function("step", [xm], [states[:, -1], states])
    return one, step.mapaccum("chunk", CHUNK)


def _held_run(loop: ClosedLoop, held, x0: np.ndarray, periods: int, T: float, sub: int):
    """The grid times and states of ``periods`` held periods from ``x0`` (CHUNK periods
    per compiled call while they fit, then one by one); a failed integration (the state
    blew up) ends the run at the last period integrated."""
    blocks, x, done = [x0[:, None]], x0, 0
    one, chunk = held
    while done < periods:
        whole = chunk is not None and periods - done >= CHUNK
        try:
            states = np.asarray(chunk(x)[1] if whole else one(x, loop.u(x)))
        except RuntimeError:
            if not whole:
                break
            chunk = None  # redo it period by period, to end at the failing period
            continue
        blocks.append(states)
        x = states[:, -1]
        done += states.shape[1] // sub
        if not np.all(np.isfinite(x)) or _left(loop, states[:, -1]):
            break
    X = np.hstack(blocks).T
    t = np.concatenate([[0.0], T * np.arange(1, len(X)) / sub])
    return t, X


def _left(loop: ClosedLoop, state: np.ndarray) -> bool:
    """Whether pi(state) is outside the workspace box Y."""
    lo, hi = _in_workspace(loop.problem)
    y = np.asarray(loop.signals(state)[1]).ravel()
    return not bool(np.all((y >= lo) & (y <= hi)))


def _inside(loop: ClosedLoop, t: np.ndarray, X: np.ndarray):
    """The samples up to the last one before pi(x) first leaves Y, and whether it left."""
    lo, hi = _in_workspace(loop.problem)
    Y = np.asarray(loop.signals.map(len(t))(X.T)[1]).T
    ok = np.all(np.isfinite(Y) & (Y >= lo) & (Y <= hi), axis=1)
    if ok.all():
        return t, X, False
    first = max(int(np.argmin(ok)), 1)
    return t[:first], X[:first], True


def _sampled_trajectory(loop: ClosedLoop, monitor: Monitor | None, t, X, left: bool) -> dict:
    """The Trajectory fields of a sampled run: the monitors' extremes on its grid."""
    batch = loop.signals.map(len(t))(X.T)
    h = np.asarray(batch[0]).ravel()
    err = np.asarray(batch[2]).ravel()
    k = int(np.argmin(h))
    traj = dict(
        t=t,
        x=X,
        h=h,
        tracking_error=err,
        min_h=float(h[k]),
        min_h_time=float(t[k]),
        max_tracking_error=float(np.max(err)),
        left_workspace=left,
        end_time=float(t[-1]),
        y=np.asarray(batch[1]).T,
        extra={},
    )
    if monitor is not None:
        V, B = _certificate_signals(monitor, X, h, np.asarray(batch[3]).T)
        j, i = int(np.argmax(V)), int(np.argmin(B))
        traj.update(V=V, B=B, max_V=float(V[j]), min_B=float(B[i]))
        traj["extra"].update(max_V_time=float(t[j]), min_B_time=float(t[i]))
    return traj

"""The high-precision reference the emitted code is checked against (mpmath, 32 digits).

The reference evaluates exact symbolic objects, independently of the casadi graph the code
was printed from, re-derived from the problem's declarations as in docs/method.md,
section 2:

- h (the plain log-sum-exp composition), grad h, a = L_g h, s = ||a||^2,
  b = -L_f h - alpha h + s/eps [+ ||grad h||^2/sigma] and N = b - a . kappa_d by sympy
  differentiation of the declared constraints, f, g and kappa_d;
- kappa = kappa_d + c(N, s) a^T with the coefficient c = phi(N/s) of the declared kind in
  its exact division-free form where N < 0 (``tau s / (k (R - N))`` for the Sontag kinds,
  R = sqrt(N^2 + tau s^2)) and the plain form where N >= 0 (``(N + R)/(k s)``), the same
  function (module docstring of :mod:`romsynth.filters.rom`); where s = 0 and N < 0 its value
  is the limit kappa_d, and where s = 0 and N >= 0 the filter is undefined;
- J_kappa = J_kappa_d + a^T (c_N grad N + c_s grad s) + c J_a, with the exact partial
  derivatives of c and the exact gradients of N, s and a;
- the interface, T and V = z'Pz from the problem's (or the certificate's) expressions.

*Constants.* The emitted code holds each constant of the problem as the nearest double
(``repr`` literals of the values :func:`romsynth.filters.rom._to_casadi` computes). Near the
points where the filter is undefined kappa is ill-conditioned in those constants (an
obstacle centre 0.8 is 0.8 + 4.4e-17 in double: at 1e-6 from it kappa moves by 1e-10
relative), which no double implementation can avoid. The reference therefore uses the
*same* constants: every numeric subtree of every expression is replaced by the exact
rational value of its double, as the translation to casadi does. :meth:`Reference.exact`
evaluates with the exact constants instead (reported for kappa, not a pass condition).
The re-derivation is cross-checked against the filter's own exact N and s.

Every value is computed at 32 significant digits and rounded to the nearest double once,
so the reference adds at most half an ulp to the measured error.
"""

from __future__ import annotations

import multiprocessing as mp_context
from collections.abc import Sequence
from dataclasses import dataclass

import mpmath
import numpy as np
import sympy as sp

from romsynth.core import symbols
from romsynth.emit.functions import CertificateData
from romsynth.filters.rom import RomFilter, multiplier_phi
from romsynth.spec.problem import Problem

__all__ = ["Reference", "DPS"]

DPS = 32
_CONSTANT_DPS = 80


def _hoist(expr: sp.Expr, table: dict, memo: dict) -> sp.Expr:
    """Numeric subtrees (except integers and exponents) -> symbols bound to mpf constants."""
    if expr in memo:
        return memo[expr]
    if isinstance(expr, sp.Integer) or expr.is_Symbol or not expr.args and not expr.is_number:
        out = expr
    elif expr.is_number:
        if expr not in table:
            table[expr] = sp.Symbol(f"_k{len(table)}")
        out = table[expr]
    elif isinstance(expr, sp.Pow) and expr.exp.is_number:
        out = sp.Pow(_hoist(expr.base, table, memo), expr.exp)
    else:
        out = expr.func(*[_hoist(a, table, memo) for a in expr.args])
    memo[expr] = out
    return out


def _lambdify(args: Sequence[sp.Symbol], exprs: Sequence[sp.Expr]):
    """mpmath function of ``args``; constants are evaluated once, to 80 digits."""
    table: dict = {}
    memo: dict = {}
    body = [_hoist(sp.sympify(e), table, memo) for e in exprs]
    with mpmath.workdps(_CONSTANT_DPS):
        names = {str(sym): mpmath.mpf(sp.N(value, _CONSTANT_DPS)) for value, sym in table.items()}
    return sp.lambdify(list(args), body, modules=[names, "mpmath"], cse=True, dummify=True)


@dataclass(frozen=True)
class _Coefficient:
    """c(N, s) = phi(N/s) and its partial derivatives, one form per sign of N.

    The Gaussian hazard's derivatives cancel catastrophically for large z = N/(tau s)
    (``r' = r (r - z)`` with ``r ~ z``: about ``2 log10 z`` digits are lost), so they are
    evaluated with that many extra digits.
    """

    negative: object  # (N, s) -> [c, c_N, c_s] for N < 0
    positive: object  # for N >= 0 (qp: N > 0)
    strict: bool  # qp switches at N > 0, the others at N < 0
    boost_tau: object = None  # tau for the Gaussian kind, else None

    def __call__(self, N, s):
        use_negative = N <= 0 if self.strict else N < 0
        form = self.negative if use_negative else self.positive
        if self.boost_tau is None:
            return form(N, s)
        z = abs(N / (self.boost_tau * s))
        extra = 10 + 2 * int(mpmath.log10(1 + z))
        with mpmath.extradps(extra):
            return [+v for v in form(N, s)]


def coefficient_forms(kind: str, tau: sp.Expr | None) -> tuple[sp.Expr, sp.Expr, tuple]:
    """The exact coefficient c(N, s) for N < 0 and for N >= 0, and the symbols (N, s)."""
    N, s = symbols.internal("N", real=True), symbols.internal("s", real=True)
    if kind == "qp":
        return sp.Integer(0), N / s, (N, s)
    if kind == "softplus":
        e = tau * sp.log(1 + sp.exp(N / (tau * s)))
        return e, e, (N, s)
    if kind == "gaussian":
        z = N / (tau * s)
        e = tau * sp.sqrt(2 / sp.pi) * sp.exp(-(z**2) / 2) / sp.erfc(z / sp.sqrt(2))
        return e, e, (N, s)
    k = 2 if kind == "half_sontag" else 1
    R = sp.sqrt(N**2 + tau * s**2)
    return tau * s / (k * (R - N)), (N + R) / (k * s), (N, s)


def _coefficient(kind: str, tau: sp.Expr | None) -> _Coefficient:
    neg, pos, (N, s) = coefficient_forms(kind, tau)
    rows = [[e, sp.diff(e, N), sp.diff(e, s)] for e in (neg, pos)]
    boost = _mp(tau) if kind == "gaussian" else None
    return _Coefficient(_lambdify((N, s), rows[0]), _lambdify((N, s), rows[1]), kind == "qp", boost)


def check_coefficient(kind: str, tau: sp.Expr | None, points: int = 24, seed: int = 0) -> float:
    """Largest relative gap between :func:`coefficient_forms` and ``phi(N/s)`` of filters.

    Guards the reference against a transcription error: the forms must agree with the
    filter module's own definition of phi (``multiplier_phi``) at 32 digits.
    """
    u = symbols.internal("u", real=True)
    phi = sp.lambdify([u], multiplier_phi(kind, u, tau), modules="mpmath", dummify=True)
    coef = _coefficient(kind, tau)
    rng = np.random.default_rng(seed)
    worst = mpmath.mpf(0)
    with mpmath.workdps(DPS):
        for _ in range(points):
            N = mpmath.mpf(float(rng.normal() * 3))
            s = mpmath.mpf(float(rng.uniform(0.01, 4)))
            want = phi(N / s)
            got = coef(N, s)[0]
            worst = max(worst, abs(got - want) / max(abs(want), mpmath.mpf(1e-30)))
    return float(worst)


def rounded(expr):
    """``expr`` with every numeric subtree replaced by the exact value of its double.

    Mirrors :func:`romsynth.filters.rom._to_casadi`, which turns the topmost numeric subtree
    into ``float(evalf(30))``; matrices entry by entry.
    """
    if isinstance(expr, sp.MatrixBase):
        return sp.ImmutableMatrix(expr.shape[0], expr.shape[1], [rounded(e) for e in expr])
    if not isinstance(expr, sp.Basic):
        return sp.Rational(float(expr))
    if expr.is_number and not expr.has(sp.I):
        return sp.Rational(complex(expr.evalf(30)).real)
    if expr.is_Symbol or not expr.args:
        return expr
    return expr.func(*[rounded(a) for a in expr.args])


@dataclass(frozen=True)
class RomModel:
    """h, a, s, b, N, kappa_d of the filter, derived from the declarations (sympy)."""

    y: tuple[sp.Symbol, ...]
    h: sp.Expr
    a: tuple[sp.Expr, ...]
    s: sp.Expr
    N: sp.Expr
    kappa_d: tuple[sp.Expr, ...]
    kind: str
    tau: sp.Expr | None

    @staticmethod
    def of(problem: Problem, rom_filter: RomFilter, constants) -> RomModel:
        """``constants`` is :func:`rounded` (the code's constants) or the identity (exact)."""
        q = rom_filter.params
        y = rom_filter.y
        parts = [constants(c.h) for c in problem.safety.constraints]
        if len(parts) == 1:
            h = parts[0]
        else:
            k = constants(q.sharpness)
            h = -sp.log(sp.Add(*[sp.exp(-k * p) for p in parts])) / k
        f = constants(problem.rom.drift)
        g = constants(problem.rom.actuation)
        kd = constants(problem.safety.desired)
        grad = [sp.diff(h, v) for v in y]
        n, m = len(y), g.shape[1]
        a = [sp.Add(*[grad[i] * g[i, j] for i in range(n)]) for j in range(m)]
        s = sp.Add(*[aj**2 for aj in a])
        b = -sp.Add(*[grad[i] * f[i] for i in range(n)]) - constants(q.alpha) * h
        b += s / constants(q.epsilon)
        if q.sigma is not None:
            b += sp.Add(*[gi**2 for gi in grad]) / constants(q.sigma)
        N = b - sp.Add(*[a[j] * kd[j] for j in range(m)])
        tau = None if q.tau is None else constants(q.tau)
        return RomModel(tuple(y), h, tuple(a), s, N, tuple(kd), q.kind, tau)


def _key(v) -> object:
    """A cheap exact hash key of an mpf (its internal tuple)."""
    return v._mpf_ if isinstance(v, mpmath.mpf) else v


def _monomial(z, exponents):
    out = mpmath.mpf(1)
    for zi, e in zip(z, exponents, strict=True):
        out *= zi**e
    return out


def _mp(value) -> mpmath.mpf:
    r = sp.Rational(value)
    return mpmath.mpf(int(r.p)) / int(r.q)


_WORKER: tuple | None = None


def _table_chunk(chunk: tuple[np.ndarray, np.ndarray]) -> tuple[list, list]:
    return _WORKER._rows(*chunk)


def _stack_rows(rows: list[dict | None]) -> dict[str, np.ndarray]:
    template = next((r for r in rows if r is not None), {})
    out = {}
    for key, first in template.items():
        arr = np.full((len(rows), len(first)), np.nan)
        for k, r in enumerate(rows):
            if r is not None:
                arr[k] = r[key]
        out[key] = arr
    return out


class Reference:
    """Exact reference values of every emitted function at given points (module docstring)."""

    def __init__(
        self,
        problem: Problem,
        rom_filter: RomFilter,
        control: sp.MatrixBase | None,
        cert: CertificateData | None,
    ) -> None:
        self.n, self.m = rom_filter.n, rom_filter.m
        model = RomModel.of(problem, rom_filter, rounded)
        self._model_fns = self._model(model)
        self._exact_model = RomModel.of(problem, rom_filter, lambda e: e)
        self._exact_fns: tuple | None = None
        self._filter = rom_filter
        y = model.y
        x = problem.fom.states
        rom = problem.rom
        on_x = dict(zip(y, rounded(rom.state_projection), strict=True))
        fg = [e.xreplace(on_x) for e in (*rounded(rom.drift), *rounded(rom.actuation))]
        self._pi = _lambdify(
            x, [*rounded(rom.state_projection), *rounded(rom.control_projection), *fg]
        )
        r = list(problem.interface.reference)
        rff = list(problem.interface.feedforward or sp.symbols(f"_rff0:{self.m}"))
        args = [*x, *r, *rff]
        self._control = None if control is None else _lambdify(args, list(rounded(control)))
        self._T = None
        self._P = self._mu = self._V_terms = None
        if cert is not None and cert.has_V:
            T = rounded(sp.ImmutableMatrix([e for _, e in cert.coordinates]))
            self._T = _lambdify(args, list(T))
            self._P = [[_mp(float(v)) for v in row] for row in cert.P]
            if cert.V_terms is not None:
                self._V_terms = [(e, _mp(float(c))) for e, c in cert.V_terms]
            if cert.mu is not None:
                self._mu = _mp(float(cert.mu))
        self._cache: dict[tuple, dict | None] = {}

    def _model(self, model: RomModel) -> tuple:
        y = model.y
        values = [model.h, model.N, model.s, *model.a, *model.kappa_d]
        grad = [sp.diff(model.N, v) for v in y] + [sp.diff(model.s, v) for v in y]
        ja = [sp.diff(ai, v) for ai in model.a for v in y]
        jkd = [sp.diff(ki, v) for ki in model.kappa_d for v in y]
        # one function: the values and their derivatives share subexpressions
        return _lambdify(y, values + grad + ja + jkd), _coefficient(model.kind, model.tau)

    # ------------------------------------------------------------------------- y level
    def y_values(self, yv: Sequence) -> dict | None:
        """h, kappa, J at a point (mpf list); None where the filter is undefined."""
        key = ("y", *(_key(v) for v in yv))
        if key not in self._cache:
            self._cache[key] = self._y_values(yv, self._model_fns)
        return self._cache[key]

    def _y_values(self, yv: Sequence, fns: tuple) -> dict | None:
        function, coef = fns
        n, m = self.n, self.m
        vals = function(*yv)
        h, N, s = vals[0], vals[1], vals[2]
        a, kd = vals[3 : 3 + m], vals[3 + m : 3 + 2 * m]
        jac = vals[3 + 2 * m :]
        gN, gs = jac[:n], jac[n : 2 * n]
        Ja = jac[2 * n : 2 * n + m * n]
        Jkd = jac[2 * n + m * n :]
        if s == 0:
            out = None if N >= 0 else {"h": h, "kappa": list(kd), "J": list(Jkd), "N": N}
        else:
            c, cN, cs = coef(N, s)
            dc = [cN * gN[j] + cs * gs[j] for j in range(n)]
            kappa = [kd[i] + c * a[i] for i in range(m)]
            J = [
                Jkd[i * n + j] + a[i] * dc[j] + c * Ja[i * n + j]
                for i in range(m)
                for j in range(n)
            ]
            out = {"h": h, "kappa": kappa, "J": J, "N": N}
        return out

    # ------------------------------------------------------------------------- x level
    def x_values(self, xv: Sequence) -> dict | None:
        """r, r_ff, u, V, B at a FOM state; None where the filter is undefined at pi(x)."""
        key = ("x", *(_key(v) for v in xv))
        if key not in self._cache:
            self._cache[key] = self._x_values(xv)
        return self._cache[key]

    def _x_values(self, xv: Sequence) -> dict | None:
        n, m = self.n, self.m
        proj = self._pi(*xv)
        yv, psi = proj[:n], proj[n : n + m]
        yr = self.y_values(yv)
        if yr is None:
            return None
        f, g = proj[n + m : 2 * n + m], proj[2 * n + m :]
        ydot = [f[i] + sum(g[i * m + k] * psi[k] for k in range(m)) for i in range(n)]
        J = yr["J"]
        r = yr["kappa"]
        r_ff = [sum(J[i * n + j] * ydot[j] for j in range(n)) for i in range(m)]
        out = {"r": r, "r_ff": r_ff, "h": yr["h"]}
        args = [*xv, *r, *r_ff]
        if self._control is not None:
            out["u"] = list(self._control(*args))
        if self._T is not None:
            z = list(self._T(*args))
            if self._V_terms is None:
                V = sum(self._P[i][j] * z[i] * z[j] for i in range(len(z)) for j in range(len(z)))
            else:
                V = sum(c * _monomial(z, e) for e, c in self._V_terms)
            out["V"] = V
            if self._mu is not None:
                out["B"] = yr["h"] - V / self._mu
        return out

    def row(self, level: str, point: Sequence[float]) -> dict[str, list[float]] | None:
        """Every emitted function's flattened reference outputs at one point (doubles).

        ``level`` is ``y`` (h, kappa, jacobian at a ROM point) or ``x`` (command,
        interface, step, V, B at a FOM state); None where the filter is undefined.
        """
        with mpmath.workdps(DPS):
            args = [mpmath.mpf(float(v)) for v in point]
            if level == "y":
                yr = self.y_values(args)
                if yr is None:
                    return None
                vals = {"h": [yr["h"]], "kappa": yr["kappa"], "jacobian": yr["J"]}
            else:
                xr = self.x_values(args)
                if xr is None:
                    return None
                vals = {"command": xr["r"] + xr["r_ff"]}
                if "u" in xr:
                    vals["interface"] = xr["u"]
                    vals["step"] = xr["u"] + [1]
                if "V" in xr:
                    vals["V"] = [xr["V"]]
                if "B" in xr:
                    vals["B"] = [xr["B"]]
            return {k: [float(v) for v in vs] for k, vs in vals.items()}

    def tables(
        self, ys: np.ndarray, xs: np.ndarray, workers: int = 1
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """:meth:`row` at every ROM point and every FOM state (NaN rows where undefined).

        ``xs[k]`` should lift ``ys[k]`` (pi(xs[k]) = ys[k]): both are evaluated together, so
        the ROM values are computed once. With ``workers > 1`` the points are split over
        forked processes (the reference is pure Python, each point independent).
        """
        ys, xs = np.asarray(ys, float), np.asarray(xs, float)
        idx = [c for c in np.array_split(np.arange(len(ys)), max(1, workers)) if len(c)]
        chunks = [(ys[c], xs[c]) for c in idx]
        if workers > 1 and len(chunks) > 1 and "fork" in mp_context.get_all_start_methods():
            global _WORKER
            _WORKER = self
            try:
                with mp_context.get_context("fork").Pool(len(chunks)) as pool:
                    parts = pool.map(_table_chunk, chunks)
            finally:
                _WORKER = None
        else:
            parts = [self._rows(*c) for c in chunks]
        rows_y = [r for part in parts for r in part[0]]
        rows_x = [r for part in parts for r in part[1]]
        return _stack_rows(rows_y), _stack_rows(rows_x)

    def _rows(self, ys: np.ndarray, xs: np.ndarray) -> tuple[list, list]:
        out_y, out_x = [], []
        for y, x in zip(ys, xs, strict=True):
            out_y.append(self.row("y", y))
            out_x.append(self.row("x", x))
        return out_y, out_x

    def exact(self, point: np.ndarray) -> list[float] | None:
        """kappa at a ROM point with the problem's exact constants (not the code's doubles)."""
        model = self._exact_model
        if self._exact_fns is None:
            values = _lambdify(model.y, [model.N, model.s, *model.a, *model.kappa_d])
            self._exact_fns = (values, _coefficient(model.kind, model.tau))
        values, coef = self._exact_fns
        m = self.m
        with mpmath.workdps(DPS):
            vals = values(*[mpmath.mpf(float(v)) for v in point])
            N, s, a, kd = vals[0], vals[1], vals[2 : 2 + m], vals[2 + m :]
            if s == 0:
                return None if N >= 0 else [float(v) for v in kd]
            c = coef(N, s)[0]
            return [float(kd[i] + c * a[i]) for i in range(m)]

    def derivation_gap(self, points: np.ndarray) -> float:
        """Largest relative gap of the re-derived N and s to the filter's own (exact constants).

        Guards the reference against a derivation error: :class:`RomModel` must agree with
        ``RomFilter.N`` and ``RomFilter.s`` at 32 digits.
        """
        model, f = self._exact_model, self._filter
        mine = _lambdify(model.y, [model.N, model.s])
        theirs = _lambdify(f.y, [f.N, f.s])
        worst = mpmath.mpf(0)
        with mpmath.workdps(DPS):
            for p in points:
                args = [mpmath.mpf(float(v)) for v in p]
                for u, v in zip(mine(*args), theirs(*args), strict=True):
                    worst = max(worst, abs(u - v) / max(abs(v), mpmath.mpf(1)))
        return float(worst)

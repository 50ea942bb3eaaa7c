"""The searches of Theorem 2: the lambda sweep, the cbar fixed point, the beta_cap fixed point.

The arithmetic they decide with is :mod:`romsynth.theorem.arithmetic` (exact rationals);
here only the choices are made:

- :func:`sweep`: the route's program solved at decay rates lambda in (alpha, lambda_max),
  every answer checked exactly, then the edge of feasibility refined by bisection;
- :func:`conclude`: the fixed point between c and the region Y_cbar the bounds are taken
  over (docs/method.md, section 2): a candidate cbar is accepted only when c <= cbar;
- :func:`capped_outcome`: when d depends on the error z, delta is bounded over
  Y_c x {z'Pz <= beta_cap} and beta <= beta_cap is required (a second fixed point).

A candidate is a simulation function of the route (``routes.protocol``): it offers
``answer``, ``check`` (``P``, ``decay``, ``gamma``, ``rho``) and ``start_value(setting)``.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

from romsynth.certificate.records import Quantity
from romsynth.core import exact
from romsynth.theorem import arithmetic as thm
from romsynth.theorem.gains import gains_of
from romsynth.theorem.region import (
    Bounds,
    bounds_over,
    delta_over_box,
    delta_over_ellipsoid,
    disturbance_model,
    region_cap,
)

__all__ = [
    "CAP_FACTOR",
    "Final",
    "Outcome",
    "SweepPoint",
    "capped_outcome",
    "conclude",
    "sweep",
    "w_box",
]

CAP_FACTOR = 2  # the safety factor over the smallest beta the fixed point accepts
_CAP_STEPS = 6  # trial caps (each doubling at least) before giving up
_CAP_GROWTH = 16  # ... and growing at most this much per step
_SOUND_ANSWERS = 3  # answers bounded soundly, the best of a sampled screen of all
_EDGE_STEPS = 8  # bisections at the edge of feasibility


# ---------------------------------------------------------------------------- lambda sweep
@dataclass(frozen=True)
class SweepPoint:
    """One solve of the sweep: the decay rate, the solver's answer, whether it checked."""

    decay: float
    gamma: float | None
    solver: str
    status: str
    fallback: str
    checked: bool

    def record(self) -> dict[str, object]:
        return {
            "lambda": self.decay,
            "gamma": self.gamma,
            "solver": self.solver,
            "status": self.status,
            "fallback": self.fallback,
            "checked": self.checked,
            "c": None,
        }


def sweep(program, grid, wrap) -> tuple[tuple[Any, ...], tuple[SweepPoint, ...]]:
    """Solve ``program`` at every decay rate of ``grid``, then bisect the feasibility edge.

    Returns the exactly checked answers, each wrapped as ``wrap(answer, check)`` (the
    route's simulation function), and every solve as a :class:`SweepPoint`.
    """
    found, points = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for lam in grid:
            _solve(program, float(lam), found, points)
        _refine_edge(program, grid, found, points)
    return tuple(wrap(a, c) for a, c in found), tuple(points)


def _solve(program, lam: float, found: list, points: list) -> bool:
    answer, check = program.solve_checked(lam)
    ok = check is not None and check.holds
    points.append(
        SweepPoint(
            lam,
            answer.gamma,
            answer.solver,
            answer.status,
            getattr(answer, "fallback", ""),
            ok,
        )
    )
    if ok:
        found.append((answer, check))
    return ok


def _refine_edge(program, grid, found: list, points: list) -> None:
    """Bisect between the largest checked lambda and the next grid point (the edge of
    feasibility, where the largest decay rate lies); the sweep itself stays the basis."""
    if not found:
        return
    best = max(float(a.decay) for a, _ in found)
    above = [float(g) for g in grid if float(g) > best]
    if not above:
        return
    low, high = best, min(above)
    for _ in range(_EDGE_STEPS):
        mid = (low + high) / 2
        if _solve(program, mid, found, points):
            low = mid
        else:
            high = mid


# ------------------------------------------------------------------------ the outcomes
@dataclass(frozen=True)
class Outcome:
    """c and everything behind it for one simulation function and one region."""

    function: Any
    beta: thm.BetaChoice
    mu: Fraction | None
    iota: Fraction | None
    wbar: Fraction | None
    c: Fraction | None
    v0: Fraction | None
    reason: str
    delta: Quantity | None = None  # d depends on z: the delta bounded for this answer's P
    beta_cap: Fraction | None = None  # ... over {z'Pz <= beta_cap}, and beta <= beta_cap

    @property
    def check(self):
        return self.function.check

    @property
    def answer(self):
        return self.function.answer


@dataclass(frozen=True)
class Final:
    """The result of the cbar fixed point: the region, its bounds, the chosen outcome."""

    cbar: float
    bounds: Bounds
    outcome: Outcome
    closed: bool  # some candidate region closed (c <= cbar)
    cap: float  # the largest cbar clear of the obstacle centres


def _fmt(value: Fraction | float | None) -> str:
    return "none" if value is None else f"{float(value):.6g}"


def conclude(s, candidates) -> Final:
    """The fixed point between c and Y_c (docs/method.md, section 2).

    A candidate cbar is accepted only when the bounds computed over Y_cbar give
    c <= cbar. Candidates start at the largest cbar clear of the infeasible set
    {a = 0, b >= 0}; after an accepted candidate the next one is 1.05 c (tighter bounds,
    likely still closing; stop once c improves by less than 10%), after a rejected one
    cbar / 2 (away from the obstacle centres the bounds can drop sharply) until the miss
    shrinks by less than 5%. The smallest accepted candidate is kept.
    """
    cap = region_cap(s)
    first = accepted = previous_miss = None
    cbar = cap
    for _ in range(s.options.candidates):
        s.stage(f"bounds over Y_c with cbar = {cbar:.4g}")
        bounds = bounds_over(s, cbar)
        outcome = _best_outcome(s, candidates, bounds)
        closes = bounds.separated and outcome.c is not None and float(outcome.c) <= cbar
        s.progress(
            f"  cbar = {cbar:.4g}: c = {_fmt(outcome.c)}, ISSf separation "
            f"{_fmt(bounds.separation.value)} -> {'closes' if closes else 'open'}"
            + (f" ({outcome.reason})" if outcome.reason else "")
        )
        if _closer(outcome, cbar, first):
            first = (cbar, bounds, outcome)  # the closest miss, reported when none closes
        if closes:
            improved = accepted is None or float(outcome.c) < 0.9 * float(accepted[2].c)
            accepted = (cbar, bounds, outcome)
            if outcome.c == 0 or not improved:
                break
            cbar = float(outcome.c) * 1.05
        elif accepted is not None:
            break
        else:
            metric = _miss(outcome, cbar)
            if previous_miss is not None and metric is not None and metric > 0.95 * previous_miss:
                break  # shrinking the region no longer helps: the miss is structural
            previous_miss = metric
            cbar = cbar / 2
    return Final(*(accepted or first), accepted is not None, cap)


def _miss(outcome: Outcome, cbar: float) -> float | None:
    """How far an open candidate is from closing: c - cbar, else the small-gain factor."""
    if outcome.c is not None:
        return float(outcome.c) - cbar
    return outcome.beta.small_gain


def _closer(outcome: Outcome, cbar: float, best) -> bool:
    """Whether this attempt is a closer miss than ``best`` (c - cbar, else small gain)."""
    if best is None:
        return True
    best_cbar, _, best_outcome = best
    if outcome.c is not None:
        return best_outcome.c is None or float(outcome.c) - cbar < float(best_outcome.c) - best_cbar
    if best_outcome.c is not None:
        return False
    mine, theirs = outcome.beta.small_gain, best_outcome.beta.small_gain
    return mine is not None and (theirs is None or mine < theirs)


def _best_outcome(s, candidates, bounds: Bounds) -> Outcome:
    if bounds.on_z is not None and bounds.on_z.ok:
        candidates = _screen(s, candidates, bounds)
    outcomes = [_outcome(s, f, bounds) for f in candidates]
    good = [o for o in outcomes if o.c is not None]
    if not good:
        # report the closest miss: the smallest small-gain factor
        return min(
            outcomes, key=lambda o: o.beta.small_gain if o.beta.small_gain is not None else math.inf
        )
    # minimise c; ties: the larger mu (the least conservative B), then the larger lambda
    return min(good, key=lambda o: (o.c, -(o.mu or 0), -float(o.check.decay)))


def _screen(s, candidates, bounds: Bounds) -> list:
    """The few candidates worth a sound delta (each has its own P, hence its own delta).

    Every candidate is first evaluated with a *sampled* delta over its own Y_c x
    {z'Pz <= beta_cap} (a lower estimate: the ranking is optimistic, never the proof); the
    best ``_SOUND_ANSWERS`` by that c are then bounded soundly by :func:`_outcome`.
    """
    estimate = bounds.on_z.sampler(s.box, bounds.cbar)

    def sampled(check, cap: Fraction) -> Quantity:
        value = estimate(check.P, cap)
        return Quantity("delta", value if math.isfinite(value) else None, "sampled", "screen")

    previews = [(capped_outcome(s, f, bounds, sampled), f) for f in candidates]

    def rank(item):
        o = item[0]
        small = o.beta.small_gain if o.beta.small_gain is not None else math.inf
        if o.c is None:
            return (1, small, 0.0, 0.0)
        return (0, float(o.c), -float(o.mu or 0), -float(o.check.decay))

    previews.sort(key=rank)
    return [f for _, f in previews[:_SOUND_ANSWERS]]


def _outcome(s, function, bounds: Bounds) -> Outcome:
    if bounds.on_z is not None:
        return capped_outcome(s, function, bounds)
    v0 = _start_value(s, function)
    return outcome_at(s, function, bounds, v0, beta_max(s.dynamics, function.check))


def _start_value(s, function) -> Fraction | None:
    """A rigorous upper bound of V(x0) (of sup V over a start box), or None (not enclosed)."""
    return function.start_value(s)


# ---------------------------------------------------------- beta_cap (d depends on z)
@dataclass
class _Trials:
    """The trial caps of one candidate: (outcome, the beta the fixed point needs)."""

    tried: list = dataclasses.field(default_factory=list)

    def closing(self, o: Outcome, cbar: float) -> bool:
        return (o.c is not None and float(o.c) <= cbar) or o.delta.value is None


def capped_outcome(s, function, bounds: Bounds, delta_at=None) -> Outcome:
    """The outcome when d depends on z: delta over Y_c x {z'Pz <= beta_cap}, beta <= beta_cap.

    delta is bounded over the ellipsoid of this answer's P at a trial level beta_cap, and
    the fixed point (Definition 1) may then choose beta only up to beta_cap, so Omega_beta
    lies in the set over which delta holds. Trial caps: the largest level inside the
    declared coordinate bounds (:func:`beta_max`) first; then, from below, ``CAP_FACTOR``
    times the smallest beta the fixed point accepts (and that holds the start), each
    rejected cap raised to twice what the fixed point then needs (at least 2, at most
    ``_CAP_GROWTH`` times the cap), ``_CAP_STEPS`` times at most, and no further once the
    fixed point's need grows faster than the cap (delta grows with the cap: a larger one
    cannot close). The first cap whose c closes (c <= cbar) is kept, else the
    smallest c, else the closest miss with every tried cap in the reason.

    ``delta_at(check, cap) -> Quantity`` replaces the sound bound (the sampled screen).
    """
    on_z = bounds.on_z
    v0 = _start_value(s, function)
    if not on_z.ok:
        return _failed(function, v0, f"delta is not bounded: {on_z.reason}")
    if delta_at is None:
        region = s.region(on_z.h, bounds.cbar)

        def delta_at(chk, cap: Fraction) -> Quantity:
            return delta_over_ellipsoid(s, on_z, region, chk.P, cap)

    trials = _Trials()

    def attempt(cap: Fraction) -> Outcome:
        return _attempt(s, function, bounds, v0, delta_at, cap, trials)

    top = beta_max(s.dynamics, function.check)
    if top is not None:
        o = attempt(top)
        if trials.closing(o, bounds.cbar):
            return o
    cap, seed = _first_cap(s, function, bounds, v0, delta_at)
    found, ending = _raise_caps(cap, top, attempt, trials, bounds.cbar)
    if found is not None:
        return found
    return _capped_result(function, v0, trials, seed, ending)


def _attempt(s, function, bounds, v0, delta_at, cap: Fraction, trials: _Trials) -> Outcome:
    """The outcome at one trial cap (recorded in ``trials`` with the beta it needs)."""
    q = delta_at(function.check, cap)
    if q.value is None:
        reason = (
            f"delta could not be bounded over Y_c x {{z'Pz <= beta_cap = {float(cap):.6g}}}"
            f": {q.how}"
        )
        o, need = _failed(function, v0, reason), None
    else:
        with_q = dataclasses.replace(bounds, delta=q)
        o = outcome_at(s, function, with_q, v0, cap)
        need = _needed_beta(s, function, with_q, v0)
    o = dataclasses.replace(o, delta=q, beta_cap=cap)
    trials.tried.append((o, need))
    return o


def _raise_caps(cap, top, attempt, trials: _Trials, cbar: float) -> tuple[Outcome | None, str]:
    """Raise the trial cap from below until one closes: (the closing outcome or None, why
    the search stopped)."""
    previous = None
    for step in range(_CAP_STEPS + 1):
        if cap is None:
            return None, ""
        if top is not None and cap >= top:
            return None, (
                f"; the next trial beta_cap = {float(cap):.6g} is not below beta_max = "
                f"{float(top):.6g}, the largest level inside the declared coordinate bounds"
            )
        if step == _CAP_STEPS:
            return None, f"; gave up after {_CAP_STEPS} trial caps from below"
        o = attempt(cap)
        if trials.closing(o, cbar):
            return o, ""
        need = trials.tried[-1][1]
        if o.beta.feasible or need is None:
            return None, ""  # a larger cap only raises delta (and c); or no level helps
        ratio = need / cap
        if previous is not None and ratio >= previous:
            return None, (
                f"; the fixed point's need grows faster than beta_cap (need / beta_cap rose "
                f"from {float(previous):.4g} to {float(ratio):.4g}): no larger cap closes"
            )
        previous = ratio
        cap = _cap_up(min(max(2 * cap, CAP_FACTOR * need), _CAP_GROWTH * cap))
    return None, ""


def _capped_result(function, v0, trials: _Trials, seed: str, ending: str) -> Outcome:
    """No cap closed: the smallest c of the trials, else the closest miss with every cap."""
    if not trials.tried:
        return _failed(function, v0, f"no trial beta_cap: {seed}")
    done = [o for o, _ in trials.tried if o.c is not None]
    if done:
        return min(done, key=lambda o: o.c)
    notes = [_trial_note(o, need) for o, need in trials.tried]
    reason = (
        "delta not bounded over any Omega_beta the fixed point can use: delta is bounded over "
        "{z'Pz <= beta_cap} and beta must not exceed beta_cap, but "
        + "; ".join(notes)
        + (f" ({seed})" if seed else "")
        + ending
    )
    last = trials.tried[-1][0]
    return dataclasses.replace(
        last, reason=reason, beta=dataclasses.replace(last.beta, reason=reason)
    )


def _trial_note(o: Outcome, need: Fraction | None) -> str:
    note = f"beta_cap = {float(o.beta_cap):.6g}: delta = {_fmt(o.delta.value)}"
    if o.delta.value is None:
        return note + f" ({o.reason})"
    if need is None:
        return note + f", {o.beta.reason or 'the fixed point has no solution'}"
    if need > o.beta_cap:
        return note + f", the fixed point needs beta >= {float(need):.6g} > beta_cap"
    return note + f", {o.reason or o.beta.reason}"


def _failed(function, v0, reason: str) -> Outcome:
    """An outcome without beta (the reason says why, with the numbers)."""
    choice = thm.BetaChoice(False, None, reason, None)
    return Outcome(function, choice, None, None, None, None, v0, reason)


def _gamma(s, check) -> Fraction:
    """gamma of the decay LMI, or 0 when w vanishes identically (d = 0 proved)."""
    return Fraction(0) if s.w_vanishes else check.gamma


def _needed_beta(s, function, bounds: Bounds, v0) -> Fraction | None:
    """The smallest beta the fixed point accepts with these bounds (and holding the start)."""
    check = function.check
    model = disturbance_model(s.dynamics.w_kind, bounds, check.rho)
    if model is None:
        return None
    choice = thm.choose_beta(model, _gamma(s, check), check.decay, minimum=v0 or Fraction(0))
    return choice.beta if choice.feasible else None


def _first_cap(s, function, bounds: Bounds, v0, delta_at) -> tuple[Fraction | None, str]:
    """``CAP_FACTOR`` x the smallest beta the fixed point accepts with delta at z = 0, and
    the numbers behind it (text).

    delta over {z'Pz <= cap} is at least delta at z = 0, so no smaller level can close;
    the value only seeds the trial caps (each is bounded soundly before it is used).
    """
    tiny = delta_at(function.check, Fraction(1, 10**12))
    if tiny.value is None:
        return None, f"delta at z = 0 could not be bounded ({tiny.how})"
    need = _needed_beta(s, function, dataclasses.replace(bounds, delta=tiny), v0)
    if need is None:
        return None, (
            f"even with delta at z = 0 alone ({tiny.value:.6g}) the fixed point "
            "beta > iota/lambda has no solution"
        )
    text = (
        f"with delta at z = 0 alone ({tiny.value:.6g}) the fixed point and the start need "
        f"beta >= {float(need):.6g}"
    )
    return _cap_up(CAP_FACTOR * max(need, Fraction(1, 10**6))), text


def _cap_up(value: Fraction) -> Fraction:
    """A short decimal >= value (6 significant digits): caps are recorded for verify."""
    if value <= 0:
        return Fraction(1, 10**6)
    scale = Fraction(10) ** (5 - math.floor(math.log10(float(value))))
    return Fraction(math.ceil(value * scale)) / scale


# ------------------------------------------------------------------- one outcome
def outcome_at(s, function, bounds: Bounds, v0, top: Fraction | None) -> Outcome:
    """beta (Definition 1), mu (eq. (gain-conditions)) and c (Theorem 2) for one candidate."""
    check = function.check
    gains = gains_of(s.problem)
    model = disturbance_model(s.dynamics.w_kind, bounds, check.rho)
    if model is None:
        missing = ", ".join(q.name for q in bounds.all() if q.value is None)
        return _failed(function, None, f"a bound could not be computed soundly ({missing})")
    gamma = _gamma(s, check)
    beta = thm.choose_beta(
        model,
        gamma,
        check.decay,
        minimum=v0 or Fraction(0),
        maximum=top,
        prefer_large=model.u1 == 0,
    )
    mu = s.problem.certificate.mu
    mu = gains.mu_max(check.rho, check.decay) if mu is None else exact.to_fraction(mu)
    if not beta.feasible:
        return Outcome(function, beta, mu, None, None, None, v0, beta.reason)
    wbar = model.wbar(beta.s)
    iota = gamma * wbar * wbar
    box = w_box(s.dynamics)
    if box is not None and wbar > box:
        return Outcome(function, beta, mu, iota, wbar, None, v0, _w_outside(wbar, box))
    if mu <= 0:
        return Outcome(function, beta, mu, iota, wbar, None, v0, "mu_max <= 0")
    delta = (
        Fraction(0) if bounds.delta.value is None else exact.to_fraction(float(bounds.delta.value))
    )
    c = gains.inflation(mu, iota, delta)
    return Outcome(function, beta, mu, iota, wbar, c, v0, "")


def _w_outside(wbar: Fraction, box: Fraction) -> str:
    return (
        f"the disturbance bound wbar = {float(wbar):.6g} exceeds the box w_bound = "
        f"{float(box):.6g} over which the sector bound L_w was taken (raise "
        "certificate.disturbance_bound, which raises L and L_w, or slow the filter)"
    )


def w_box(dynamics) -> Fraction | None:
    """The declared box |w_i| <= w_bound of a remainder that depends on w (local route)."""
    bound = getattr(dynamics, "w_bound", None)
    if bound is None:
        return None
    if isinstance(bound, sp.Rational):  # the declared bound itself
        return Fraction(int(bound.p), int(bound.q))
    return exact.to_fraction(math.nextafter(float(bound), -math.inf))  # a rational below it


def beta_max(dynamics, check) -> Fraction | None:
    """The largest beta with {z'Pz <= beta} inside the declared bounds: min b_i^2 / (P^-1)_ii."""
    if all(b is None for b in dynamics.bounds):
        return None
    P = np.array([[float(v) for v in row] for row in check.P])
    Pinv = np.linalg.inv(P)
    limits = [float(b) ** 2 / Pinv[i, i] for i, b in enumerate(dynamics.bounds) if b is not None]
    return Fraction(min(limits) * (1 - 1e-9)).limit_denominator(10**12)


# ------------------------------------------------- the box comparison (reported only)
def box_comparison(s, final: Final) -> tuple[Quantity, float | None]:
    """The chosen answer's delta, with the bounding-box bound beside it (how-text, progress).

    The box |z_i| <= sqrt(beta_cap (P^-1)_ii) around the ellipsoid holds its corners, which
    are not in it: the bound over it is what the ellipsoid map saves. It is reported only
    (never used), with the inflation c it would have given at the same lambda and beta.
    """
    bounds, outcome = final.bounds, final.outcome
    q = outcome.delta
    if q.value is None or q.label != "interval":
        return q, None
    region = s.region(bounds.on_z.h, bounds.cbar)
    boxed, half = delta_over_box(s, bounds.on_z, region, outcome.check.P, outcome.beta_cap)
    widths = ", ".join(f"{h:.6g}" for h in half)
    if boxed.upper is None:
        text = f"over the bounding box |z_i| <= ({widths}): no sound bound ({boxed.reason})"
    else:
        gain = boxed.upper / q.value if q.value else math.inf
        same = len(half) == 1 and gain <= 1 + 10 * s.options.bound_rel_tol
        text = (
            f"over the bounding box |z_i| <= sqrt(beta_cap (P^-1)_ii) = ({widths}) the "
            f"bound would be {boxed.upper:.6g} ({gain:.4g} x)"
            + (
                " (one error coordinate: the ellipsoid is an interval, its own bounding box)"
                if same
                else _box_inflation(s, bounds, outcome, boxed.upper)
            )
        )
    s.progress(
        f"  delta over Y_c x {{z'Pz <= beta_cap = {float(outcome.beta_cap):.6g}}}: sound "
        f"{q.value:.6g}, sampled {_fmt(q.lower)}; {text}"
    )
    return dataclasses.replace(q, how=f"{q.how}; {text}"), boxed.upper


def _box_inflation(s, bounds: Bounds, outcome: Outcome, value: float) -> str:
    """The c that the box bound of delta would give at the same answer, beta and mu."""
    if outcome.mu is None or not outcome.beta.feasible or not outcome.mu > 0:
        return ""
    delta = exact.to_fraction(float(value))
    q = Quantity("delta", float(value), "interval", "box")
    with_box = dataclasses.replace(bounds, delta=q)
    model = disturbance_model(s.dynamics.w_kind, with_box, outcome.check.rho)
    if model is None:
        return ""
    wbar = model.wbar(outcome.beta.s)
    iota = _gamma(s, outcome.check) * wbar * wbar
    c = gains_of(s.problem).inflation(outcome.mu, iota, delta)
    fixed = outcome.beta.beta * outcome.check.decay > iota
    return (
        f", giving c = {float(c):.6g} instead of {_fmt(outcome.c)}"
        + ("" if fixed else " and no fixed point beta > iota/lambda")
        + (f" (> cbar = {bounds.cbar:.4g}: not closed)" if float(c) > bounds.cbar else "")
    )

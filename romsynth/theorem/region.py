"""The sound bounds of Theorem 2 over the relevant region Y_cbar = {y in Y : h(y) >= -cbar}.

- delta >= sup ||d|| (eq. (issf-rom)); when d reads states outside pi(x) it is written in
  (y, z) (:class:`DeltaOnZ`) and bounded per simulation function over Y_c x
  {z'Pz <= beta_cap} (:func:`delta_over_ellipsoid`);
- A0 >= sup ||J_kappa (f + g kappa)||, A1 >= sup ||J_kappa g||_2, A2 >= sup ||J_kappa||_2,
  which bound w = rdot - r_ff (docs/method.md, section 4);
- the ISSf separation inf max(||L_g h||^2, -b) > 0 (eq. (issf-rom) holds strictly).

Each bound is a :class:`~romsynth.certificate.records.Quantity`: a sound upper bound
(label ``interval``) or, when the bounder could not prove one, the sampled value with the
reason (label ``sampled``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

from romsynth.certificate.records import Quantity
from romsynth.core import exact
from romsynth.theorem import arithmetic as thm

__all__ = [
    "DELTA_METHOD",
    "Bounds",
    "DeltaOnZ",
    "bound_quantity",
    "bounds_over",
    "delta_on_z",
    "delta_over_box",
    "delta_over_ellipsoid",
    "disturbance_model",
    "empirical_bounds",
    "region_cap",
]

DELTA_METHOD = "interval over Y_c x ellipsoid z'Pz <= beta_cap, exact rational map"


@dataclass(frozen=True)
class Bounds:
    """Sound bounds over Y_cbar (floats rounded up, None when not bounded) and labels."""

    cbar: float
    delta: Quantity
    a0: Quantity | None
    a1: Quantity | None
    a2: Quantity | None
    separation: Quantity
    # d depends on the error coordinates z: delta is bounded per simulation function (its
    # P) over Y_c x {z'Pz <= beta_cap}, and ``delta`` above is only a placeholder
    on_z: DeltaOnZ | None = None

    def all(self) -> list[Quantity]:
        return [q for q in (self.delta, self.a0, self.a1, self.a2, self.separation) if q]

    @property
    def separated(self) -> bool:
        return self.separation.value is not None and self.separation.value > 0


def region_cap(s) -> float:
    """The largest cbar for which Y_cbar stays clear of {a = 0, b >= 0} (sampled screen)."""
    from romsynth.filters.rom import Region, issf_check

    box = _workspace_bounds(s)
    h_min = _h_min_on_box(s, box)
    wide = max(abs(h_min), 1.0)
    check = issf_check(s.rom_filter, Region(tuple(box.values()), c=wide), samples=4096)
    if not check.infeasible_points:
        return wide
    lowest = min(pt.h for pt in check.infeasible_points)
    return max(-lowest, 0.0) * 0.9


def _workspace_bounds(s) -> dict:
    ws = s.problem.certificate.workspace
    return {
        v: (float(lo), float(hi)) for v, lo, hi in zip(ws.symbols, ws.lower, ws.upper, strict=True)
    }


def _h_min_on_box(s, box: dict) -> float:
    rng = np.random.default_rng(0)
    lo = np.array([b[0] for b in box.values()])
    hi = np.array([b[1] for b in box.values()])
    pts = lo + (hi - lo) * rng.random((4096, len(lo)))
    f = sp.lambdify(s.problem.rom.states, s.rom_filter.h, "numpy", dummify=True)
    values = np.asarray(f(*pts.T), dtype=float)
    return float(np.min(values))


def bound_quantity(name: str, how: str, result) -> Quantity:
    """A Quantity from a bounder result: sound upper bound, or sampled value only."""
    if result.upper is not None:
        text = exact.fraction_text(exact.to_fraction(float(result.upper)))
        return Quantity(
            name, result.upper, "interval", how, exact=text, lower=result.lower, ratio=result.ratio
        )
    return Quantity(
        name,
        result.lower,
        "sampled",
        how + f" (NO sound bound: {result.reason})",
        lower=result.lower,
    )


def _forms(forms) -> dict:
    """The identical alternatives of the main form (filters.RomFilter documents them)."""
    return {"alternatives": list(forms[1:])} if len(forms) > 1 else {}


def bounds_over(s, cbar: float) -> Bounds:
    """Sound bounds over Y_cbar; every equivalent form of kappa is offered to the bounder.

    The filter's forms (``kappa_forms``, ``jacobian_forms``, ``s_forms``, ``b_forms``) are
    algebraically identical where defined, each finite on a different part of the region
    (the division-free form near a = 0, the alternative where the filter is active), so
    the bounder intersects their finite enclosures box by box.
    """
    region = s.region(s.rom_filter.h, cbar)
    on_z = s.delta_on_z
    if on_z is None:
        delta = delta_on_y(s, region)
    elif on_z.ok and not on_z.z:  # only through y: one bound over Y_c, as for d(y)
        delta, on_z = delta_over_ellipsoid(s, on_z, region, None, None), None
    else:
        delta = on_z.placeholder()
    need_rdot = s.dynamics.w_kind in ("rdot", "rdot_and_rff")
    need_jk = need_rdot or not s.w_vanishes
    a0 = a1 = a2 = None
    if need_rdot:
        a0, a1 = _drift_bounds(s, region)
    if need_jk and ((delta.value or 0) > 0 or (on_z is not None and on_z.ok)):
        a2 = _jacobian_bound(s, region)
    return Bounds(cbar, delta, a0, a1, a2, _separation(s, region), on_z)


def _drift_bounds(s, region) -> tuple[Quantity, Quantity]:
    """A0 >= sup ||J_kappa (f + g kappa)|| and A1 >= sup ||J_kappa g||_2 over Y_c."""
    from romsynth.bounds import sup_norm, sup_spectral_norm

    p, f = s.problem, s.rom_filter
    jacobians = [sp.ImmutableMatrix(J) for J in f.jacobian_forms]
    drifts = [
        sp.ImmutableMatrix(J * (p.rom.drift + p.rom.actuation * k))
        for J, k in zip(jacobians, f.kappa_forms, strict=True)
    ]
    a0 = bound_quantity(
        "A0",
        "sup over Y_c of ||J_kappa (f + g kappa)||",
        sup_norm(drifts[0], s.box, quantity="A0", region=region, **_forms(drifts), **s.budget),
    )
    gains = [sp.ImmutableMatrix(J * p.rom.actuation) for J in jacobians]
    a1 = bound_quantity(
        "A1",
        "sup over Y_c of ||J_kappa g||_2",
        sup_spectral_norm(
            gains[0], s.box, quantity="A1", region=region, **_forms(gains), **s.budget
        ),
    )
    return a0, a1


def _jacobian_bound(s, region) -> Quantity:
    """A2 >= sup ||J_kappa||_2 over Y_c."""
    from romsynth.bounds import sup_spectral_norm

    jacobians = [sp.ImmutableMatrix(J) for J in s.rom_filter.jacobian_forms]
    return bound_quantity(
        "A2",
        "sup over Y_c of ||J_kappa||_2",
        sup_spectral_norm(
            jacobians[0], s.box, quantity="A2", region=region, **_forms(jacobians), **s.budget
        ),
    )


def _separation(s, region) -> Quantity:
    """inf over Y_c of max(||L_g h||^2, -b): positive means Y_c misses {a = 0, b >= 0}."""
    from romsynth.bounds import inf

    f = s.rom_filter
    separations = [sp.Max(s_, -b_) for s_, b_ in zip(f.s_forms, f.b_forms, strict=True)]
    # only positivity matters: a loose gap target stops as soon as it is proved
    sep = inf(
        separations[0],
        s.box,
        quantity="issf_separation",
        region=region,
        **_forms(separations),
        **{**s.budget, "rel_tol": 0.5},
    )
    if sep.rigorous is None:
        return Quantity(
            "issf_separation",
            sep.sampled,
            "sampled",
            f"inf over Y_c of max(||L_g h||^2, -b) (NO sound bound: {sep.reason})",
            lower=sep.sampled,
        )
    return Quantity(
        "issf_separation",
        sep.rigorous,
        "interval",
        exact=exact.fraction_text(exact.to_fraction(float(sep.rigorous))),
        how="inf over Y_c of max(||L_g h||^2, -b): positive means Y_c misses {a = 0, b >= 0}",
        lower=sep.sampled,
        ratio=None if not sep.rigorous or sep.sampled is None else sep.sampled / sep.rigorous,
    )


def d_on_y(s) -> tuple[sp.ImmutableMatrix, list[str]]:
    """d(x) with the states pi reads replaced by y, and the names of the states it still reads."""
    d = s.model.discrepancy
    p = s.problem
    on_y = {}
    for y, proj in zip(p.rom.states, p.rom.state_projection, strict=True):
        if proj.is_Symbol:
            on_y[proj] = y
    expr = d.closed_loop if d.closed_loop is not None else d.open_loop
    expr = sp.ImmutableMatrix(expr.subs(on_y))
    outside = sorted(str(v) for v in expr.free_symbols - set(p.rom.states))
    return expr, outside


def delta_on_y(s, region) -> Quantity:
    """delta >= sup over Y_c of ||d|| when d reads only pi(x) (zero when d = 0 is proved)."""
    from romsynth.bounds import sup_norm

    if s.model.discrepancy.verdict.exact:
        return Quantity("delta", 0.0, "symbolic", "d = 0 proved symbolically", exact="0")
    expr, outside = d_on_y(s)
    if outside:
        return Quantity(
            "delta",
            None,
            "sampled",
            f"d depends on {', '.join(outside)}, outside pi(x): not bounded on this route "
            "(the LMI, local and SOS routes bound it over Y_c x {z'Pz <= beta_cap})",
        )
    result = sup_norm(expr, s.box, quantity="delta", region=region, **s.budget)
    return bound_quantity("delta", "sup over Y_c of ||d||", result)


# ------------------------------------------------ delta when d depends on the error z
@dataclass(frozen=True)
class DeltaOnZ:
    """d as a function of (y, z): x = Phi(y, z, r), r = kappa(y), r_ff = J_kappa (f + g psi).

    Phi is the exact inverse of x -> (pi(x), T(x, r)) (``charts.inverse_map``); r is the
    ROM command kappa(pi(x)) and r_ff its feed-forward J_kappa(y) (f(y) + g(y) psi(x)), as
    the interface receives them (``model.error_dynamics``). ``forms`` holds one vector
    per identical form of kappa (``kappa_forms`` with the aligned ``jacobian_forms``), for
    the bounder's ``alternatives``. ``reason`` says why d could not be written so.
    """

    outside: tuple[str, ...]
    y: tuple[sp.Symbol, ...] = ()
    z: tuple[sp.Symbol, ...] = ()
    forms: tuple[sp.ImmutableMatrix, ...] = ()
    h: sp.Expr | None = None
    reason: str = ""

    @property
    def ok(self) -> bool:
        return not self.reason

    def placeholder(self) -> Quantity:
        what = f"d depends on {', '.join(self.outside)}, outside pi(x)"
        if not self.ok:
            return Quantity("delta", None, "sampled", f"{what}: NOT bounded: {self.reason}")
        return Quantity(
            "delta",
            None,
            "sampled",
            f"{what}: bounded for each LMI answer over Y_c x {{z'Pz <= beta_cap}}",
        )

    def sampler(self, box, cbar: float) -> Callable[[object, Fraction], float]:
        """A sampled lower estimate of sup ||d|| over Y_cbar x {z'Pz <= cap} (screening only)."""
        rng = np.random.default_rng(0)
        ys = self._sample_y(box, cbar, rng)
        k = len(self.z)
        u = rng.standard_normal((64 * k, k))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        u = np.vstack([u, u[: 16 * k] * rng.random((16 * k, 1)), np.zeros((1, k))])
        f = sp.lambdify(self.y + self.z, list(self.forms[0]), "numpy", dummify=True)

        def estimate(P, cap: Fraction) -> float:
            if not len(ys):
                return 0.0
            Pf = np.array([[float(v) for v in row] for row in P])
            M = math.sqrt(float(cap)) * np.linalg.inv(np.linalg.cholesky(Pf).T)
            zs = u @ M.T
            Y = np.repeat(ys, len(zs), axis=0)
            Z = np.tile(zs, (len(ys), 1))
            with np.errstate(all="ignore"):
                parts = [
                    np.broadcast_to(np.asarray(v, dtype=float), (len(Y),)) for v in f(*Y.T, *Z.T)
                ]
            norms = np.sqrt(sum(v * v for v in parts))
            return float(np.nanmax(norms)) if np.any(np.isfinite(norms)) else math.inf

        return estimate

    def _sample_y(self, box, cbar: float, rng) -> np.ndarray:
        """Random points and the corners of Y, kept where h >= -cbar."""
        lo, hi = np.array(box.lower), np.array(box.upper)
        n = len(self.y)
        ys = lo + (hi - lo) * rng.random((max(64, 400 * n), n))
        corners = np.array(np.meshgrid(*[[a, b] for a, b in zip(lo, hi, strict=True)]))
        ys = np.vstack([ys, corners.reshape(n, -1).T])
        h = sp.lambdify(self.y, self.h, "numpy", dummify=True)
        with np.errstate(all="ignore"):
            hv = np.broadcast_to(np.asarray(h(*ys.T), dtype=float), (len(ys),))
        return ys[hv >= -cbar]


def delta_on_z(s) -> DeltaOnZ | None:
    """d(y, z); None when d = 0 is proved or d depends on y alone (``Setting.delta_on_z``)."""
    if s.model.discrepancy.verdict.exact:
        return None
    _, outside = d_on_y(s)
    if not outside:
        return None
    on_z = _build_delta_on_z(s, tuple(outside))
    if on_z.ok:
        s.progress(
            f"  delta: d depends on {', '.join(outside)}; with x = Phi(y, z, r), r = kappa(y), "
            f"r_ff = J_kappa (f + g psi) it is bounded over Y_c x {{z'Pz <= beta_cap}} for "
            "each LMI answer"
        )
    else:
        s.progress(f"  delta: NOT bounded: {on_z.reason}")
    return on_z


def _build_delta_on_z(s, outside: tuple[str, ...]) -> DeltaOnZ:
    from romsynth.model.charts import ChartError, inverse_map

    p = s.problem
    d = s.model.discrepancy
    expr = d.closed_loop if d.closed_loop is not None else d.open_loop
    if expr is None:
        return DeltaOnZ(outside, reason="d depends on the input of a black-box interface")
    y = tuple(p.rom.states)
    fresh_y = tuple(sp.Symbol(f"_y{i}", real=True) for i in range(len(y)))
    z = tuple(sp.Symbol(f"_z{i}_{n}", real=True) for i, n in enumerate(s.dynamics.names))
    try:
        inverse = inverse_map(p, s.dynamics.expressions, fresh_y, z)
    except ChartError as exc:
        return DeltaOnZ(
            outside,
            reason=f"the FOM state cannot be written as x = Phi(y, z, r) ({exc}), so d cannot "
            "be bounded over Omega_beta",
        )
    back = dict(zip(fresh_y, y, strict=True))
    phi = {x: sp.sympify(e).xreplace(back) for x, e in inverse.items()}
    forms = _forms_on_z(s, sp.ImmutableMatrix(expr).xreplace(phi), phi)
    left = forms[0].free_symbols - set(y) - set(z)
    if left:
        return DeltaOnZ(
            outside,
            reason="with x = Phi(y, z, r), r = kappa(y) and r_ff substituted, d still depends "
            f"on {', '.join(sorted(map(str, left)))}",
        )
    if not forms[0].free_symbols & set(z):  # d reads other states, but only through y
        return DeltaOnZ(outside, y, (), tuple(forms), s.rom_filter.h)
    return DeltaOnZ(outside, y, z, tuple(forms), s.rom_filter.h)


def _forms_on_z(s, d_yz: sp.ImmutableMatrix, phi: dict) -> list[sp.ImmutableMatrix]:
    """d(y, z) with r = kappa(y) and r_ff = J_kappa (f + g psi), one per form of kappa."""
    p = s.problem
    r = tuple(p.interface.reference)
    r_ff = tuple(p.interface.feedforward or ())
    psi = sp.ImmutableMatrix(p.rom.control_projection).xreplace(phi)
    forms = []
    for kappa, J in zip(s.rom_filter.kappa_forms, s.rom_filter.jacobian_forms, strict=True):
        on_r = dict(zip(r, kappa, strict=True))
        form = d_yz
        if r_ff:
            ff = sp.ImmutableMatrix(J) * (p.rom.drift + p.rom.actuation * psi.xreplace(on_r))
            form = form.xreplace(dict(zip(r_ff, ff, strict=True)))
        forms.append(sp.ImmutableMatrix(form.xreplace(on_r)))
    return forms


def delta_over_ellipsoid(s, on_z: DeltaOnZ, region, P, cap: Fraction | None) -> Quantity:
    """The sound delta >= sup ||d(y, z)|| over Y_c x {z'Pz <= cap} (exact rational map)."""
    from romsynth.bounds import sup_norm

    forms = _forms(on_z.forms)
    if not on_z.z:  # d reads non-projected states only through pi(x): y alone
        result = sup_norm(
            on_z.forms[0], s.box, quantity="delta", region=region, **forms, **s.budget
        )
        return bound_quantity("delta", "sup over Y_c of ||d(Phi(y, z, kappa(y)))||", result)
    cap_text = f"beta_cap = {float(cap):.6g}"
    how = f"sup over Y_c x {{z'Pz <= beta_cap}} of ||d||: {DELTA_METHOD} ({cap_text})"
    try:
        result = sup_norm(
            on_z.forms[0],
            s.box,
            quantity="delta",
            region=region,
            ellipsoid=(on_z.z, P, cap),
            **forms,
            **s.budget,
        )
    except ValueError as exc:  # P not exactly positive definite, no covering map
        return Quantity(
            "delta", None, "sampled", how + f" (NO sound bound: the ellipsoid map failed: {exc})"
        )
    return bound_quantity("delta", how, result)


def delta_over_box(s, on_z: DeltaOnZ, region, P, cap: Fraction):
    """The same sup over the bounding box |z_i| <= sqrt(cap (P^-1)_ii): (bound, half-widths)."""
    from romsynth.bounds import Box, Ellipsoid, sup_norm

    box = s.box
    half = Ellipsoid(on_z.z, P, cap).half_widths()
    big = Box(
        tuple(box.symbols) + on_z.z,
        tuple(box.lower) + tuple(-h * (1 + 1e-12) for h in half),
        tuple(box.upper) + tuple(h * (1 + 1e-12) for h in half),
    )
    result = sup_norm(
        on_z.forms[0], big, quantity="delta_box", region=region, **_forms(on_z.forms), **s.budget
    )
    return result, half


def disturbance_model(w_kind: str, bounds: Bounds, rho: Fraction) -> thm.DisturbanceModel | None:
    """wbar(beta) = u0 + u1 sqrt(beta) from the bounds (None when one is not sound).

    w = J_kappa d: ||w|| <= A2 delta; w = rdot (- r_ff): ||w|| <= A0 + A1 ||psi - kappa||
    + A2 delta, with ||psi - kappa|| <= sqrt(V / rho) = sqrt(beta / rho) (eq. (lyap1)).
    """

    def up(q: Quantity | None) -> Fraction:
        return Fraction(0) if q is None or q.value is None else exact.to_fraction(float(q.value))

    if any(q.value is None for q in bounds.all()):
        return None
    delta = up(bounds.delta)
    a0, a1, a2 = up(bounds.a0), up(bounds.a1), up(bounds.a2)
    if w_kind == "jkd":
        return thm.DisturbanceModel(a2 * delta, Fraction(0))
    scale = Fraction(1) if w_kind == "rdot" else thm.SQRT2_UPPER
    inv_sqrt_rho = Fraction(1)  # rho = 1
    return thm.DisturbanceModel(scale * (a0 + a2 * delta), scale * a1 * inv_sqrt_rho)


def empirical_bounds(s, cap: float) -> Bounds:
    """delta and the ISSf separation over Y_cap (the empirical route has no w bounds)."""
    from romsynth.bounds import inf

    region = (s.rom_filter.h, sp.Float(cap))
    delta = delta_on_y(s, region)
    sep = inf(
        sp.Max(s.rom_filter.s, -s.rom_filter.b),
        s.box,
        quantity="issf_separation",
        region=region,
        **{**s.budget, "rel_tol": 0.5},
    )
    label = "interval" if sep.rigorous is not None else "sampled"
    value = sep.rigorous if sep.rigorous is not None else sep.sampled
    separation = Quantity(
        "issf_separation", value, label, "inf over Y_c of max(||L_g h||^2, -b)", lower=sep.sampled
    )
    return Bounds(cap, delta, None, None, None, separation)

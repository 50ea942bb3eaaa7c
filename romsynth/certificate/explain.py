"""The sentences a reader sees, as pure functions of exact values.

certify writes them and verify rebuilds them from the numbers it re-established, so a
sentence in a certificate is never more than what was proved. Every number in a sentence
is rounded *outward*: the inflation c is rounded up (the guarantee h >= -c shown is never
stronger than the one proved).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

__all__ = [
    "SCOPE_INVARIANT",
    "SCOPE_WHILE_IN_Y",
    "SHOWN_DIGITS",
    "round_up",
    "round_down",
    "guarantee_sentence",
    "certificate_notes",
    "Words",
]


#: Significant digits of a number shown in a sentence.
SHOWN_DIGITS = 6


def _rounded(value: Fraction, digits: int, up: bool) -> Fraction:
    if value == 0:
        return Fraction(0)
    exponent = math.floor(math.log10(abs(float(value)))) - digits + 1
    unit = Fraction(10) ** exponent
    steps = value / unit
    whole = math.ceil(steps) if up else math.floor(steps)
    return whole * unit


def round_up(value: Fraction, digits: int = SHOWN_DIGITS) -> Fraction:
    """The smallest number of ``digits`` significant digits that is >= value."""
    return _rounded(Fraction(value), digits, up=True)


def round_down(value: Fraction, digits: int = SHOWN_DIGITS) -> Fraction:
    """The largest number of ``digits`` significant digits that is <= value."""
    return _rounded(Fraction(value), digits, up=False)


def _shown(value: Fraction) -> str:
    return f"{float(value):.{SHOWN_DIGITS}g}"


def _shown_up(value, digits: int) -> str:
    """An irrational bound (a sympy number) shown rounded up to ``digits`` digits."""
    approx = Fraction(float(sp.N(value, 30)))
    return f"{float(round_up(approx * (1 + Fraction(1, 10**12)), digits)):.{digits}g}"


def guarantee_sentence(c: Fraction) -> str:
    """Theorem 2's conclusion h(pi(x(t))) >= -c, with c rounded up (never overstated)."""
    c = Fraction(c)
    if c < 0:
        raise ValueError("the inflation c is negative")
    if c == 0:
        return "h(pi(x(t))) >= 0 for all t >= 0 (no inflation: c = 0)"
    return f"h(pi(x(t))) >= -{_shown(round_up(c))} for all t >= 0"


def certificate_notes(problem, undercut: Fraction | float, c: Fraction) -> tuple[str, ...]:
    """The notes of a certificate: a combined barrier (its strength is the ``strength``
    record, against each constraint's depth over Y)."""
    notes = []
    if len(problem.safety.constraints) > 1:
        notes.append(
            "several constraints are combined by log-sum-exp; the guarantee is on the "
            "combined h, which under-approximates min_i h_i by at most "
            f"{_shown_up(undercut, 4)}"
        )
    return tuple(notes)


# ------------------------------------------------------------------ the conditions' words
@dataclass(frozen=True)
class Words:
    """What a condition says (``title``), the paper's equation it is, and the numbers behind
    its verdict in plain words (``detail``): the only prose of a condition."""

    title: str
    equation: str
    detail: str = ""


def _g(value) -> str:
    return "none" if value is None else f"{float(value):.6g}"


def separation(holds: bool, cbar: float, value) -> Words:
    """eq. (issf-rom) strictly on Y_c: inf max(||L_g h||^2, -b) > 0."""
    detail = (
        f"inf over Y_c (cbar = {cbar:.4g}) of max(||L_g h||^2, -b) = {_g(value)} > 0, and "
        "phi(u) > max(0, u) for the smooth filter kind"
        if holds
        else f"Y_c meets {{a = 0, b >= 0}} (inf max(||L_g h||^2, -b) = {_g(value)}): the "
        "condition cannot hold there (an obstacle centre or a low saddle)"
    )
    return Words("the ISSf condition a . kappa > b holds strictly on Y_c", "eq. (issf-rom)", detail)


def bound(name: str, how: str, label: str, value, lower, ratio) -> Words:
    """One sound bound (delta, A0, A1, A2): it exists, how, and how tight."""
    if value is not None and label == "interval" and lower is not None and ratio is not None:
        detail = f"sound bound {value:.6g}, sampled {lower:.6g}, ratio {ratio:.4g}"
    elif value is not None:
        detail = how if label == "symbolic" else f"{value:.6g}"
    else:
        detail = "not bounded"
    return Words(f"{name}: {how}", "docs/method.md, section 4", detail)


def delta_on_ellipsoid(holds: bool, value, lower, ratio, cap, method: str, boxed, how) -> Words:
    """bound_delta when d depends on z: the set, the method, both values and the box bound."""
    where = f"over Y_c x {{z'Pz <= beta_cap = {float(cap):.6g}}}"
    if holds:
        shown_ratio = "none" if ratio is None else f"{ratio:.4g}"
        detail = (
            f"sound bound {value:.6g}, sampled {_g(lower)}, ratio {shown_ratio}, {where} ({method})"
        )
        if boxed is not None:
            detail += f"; the bounding box of the ellipsoid would give {boxed:.6g}"
    else:
        detail = f"not bounded {where}: {how}"
    return Words(
        "delta >= sup ||d|| over Y_c x {z'Pz <= beta_cap} (d depends on z)",
        "docs/method.md, section 4 (delta = sup over Omega_beta of ||d||)",
        detail,
    )


def beta_within_cap(beta, cap) -> Words:
    return Words(
        "beta <= beta_cap: Omega_beta lies in Y_c x {z'Pz <= beta_cap}, where delta was bounded",
        "docs/method.md, section 4 (delta = sup over Omega_beta of ||d||)",
        f"beta = {float(beta):.6g} <= beta_cap = {float(cap):.6g} (exact rationals)",
    )


def beta_fixed_point(reason: str, beta, iota_over_lambda, small_gain) -> Words:
    """Definition 1's fixed point beta > iota / lambda (the reason when it has none)."""
    detail = reason or (
        f"beta = {float(beta):.6g} > iota/lambda = {float(iota_over_lambda):.6g} (small-gain "
        f"factor {small_gain:.3g} < 1)"
    )
    return Words(
        "beta > iota / lambda (Definition 1), iota = gamma wbar(beta)^2", "Definition 1", detail
    )


def gain_condition(decay, alpha, eps, mu, rho) -> Words:
    return Words(
        "lambda >= alpha + eps mu / (4 rho)",
        "eq. (gain-conditions)",
        f"lambda = {float(decay):.6g}, alpha = {float(alpha):.6g}, eps = {float(eps):.6g}, "
        f"mu = {float(mu):.6g}, rho = {float(rho):.6g}",
    )


def region_closure(closed: bool, c, cbar: float, cap: float) -> Words:
    """c <= cbar, or the closest miss with what would change it."""
    detail = (
        f"c = {float(c):.6g} <= cbar = {cbar:.6g}"
        if closed
        else f"no candidate region closes: the closest miss is cbar = {cbar:.6g}, where the "
        f"bounds give c = {float(c):.6g} > cbar (largest cbar clear of the obstacle centres: "
        f"{cap:.4g}); a smaller c needs a faster tracking loop (larger lambda, smaller gamma), "
        "a slower-varying filter (smaller ||J_kappa||), a smaller epsilon or a smaller "
        "discrepancy delta"
    )
    return Words(
        "the inflation c is no larger than the cbar of the region Y_cbar the bounds used",
        "docs/method.md, section 2",
        detail,
    )


def omega_in_whole_space() -> Words:
    return Words(
        "Omega_beta lies in the domain D",
        "Definition 1",
        "no coordinate bounds declared: D is the whole error space (the error dynamics are "
        "exactly linear everywhere)",
    )


def omega_in_domain(worst: tuple[str, Fraction] | None) -> Words:
    detail = (
        ""
        if worst is None
        else f"largest beta (P^-1)_ii / bound_i^2 = {float(round_up(worst[1])):.6g} (coordinate "
        f"{worst[0]}; at most 1 means inside)"
    )
    return Words(
        "{z'Pz <= beta} lies inside the declared coordinate bounds",
        "Definition 1 (Omega_beta in D)",
        detail,
    )


def w_in_box(wbar, box) -> Words:
    return Words(
        "||w|| <= wbar stays inside the box |w_i| <= w_bound of the sector bound",
        "mean value theorem on D x W (docs/method.md, section 3)",
        f"wbar = {float(wbar):.6g}, w_bound = {float(box):.6g}",
    )


def beta_rule(beta_cap, cap_factor: int, iota_zero: bool) -> str:
    """How the level beta of Omega_beta was chosen (the constant's provenance)."""
    if beta_cap is not None:
        return (
            f"the chosen level of Omega_beta, at most beta_cap = {float(beta_cap):.6g} "
            "(d depends on z, and delta was bounded over {z'Pz <= beta_cap}); beta_cap is "
            "the largest level inside the declared coordinate bounds when that closes, else "
            f"{cap_factor} x the smallest level the fixed point and the start accept (raised "
            "until one closes); the fixed point then takes the smallest admissible beta, or "
            "beta_cap itself when wbar does not grow with beta"
        )
    if iota_zero:
        return (
            "the chosen level of Omega_beta: iota = 0, so the largest beta that keeps "
            "Omega_beta inside the declared coordinate bounds (or that contains the start)"
        )
    return (
        "the chosen level of Omega_beta: the smallest admissible, 1.05 x the fixed point "
        "sqrt(beta) = sqrt(gamma) u0 / (sqrt(lambda) - sqrt(gamma) u1), raised to contain "
        "the start; when wbar does not grow with beta, the largest inside the coordinate "
        "bounds (a larger Omega_beta at no cost in c)"
    )


# the start (Theorem 2: x0 in W and in Omega_beta)
_START = "the start x0 lies in W = {B + c >= 0} and Omega_beta"


START_BOX = "the start box X0 lies in W = {B + c >= 0} and Omega_beta"
_SMALLER = "a smaller start box"


def start_box_in_w(ok: bool, beyond, h_low, v_up, beta, mu, c, b_plus_c) -> Words:
    """B + c >= inf h(pi(X0)) - sup V(X0) / mu + c on the whole box, sup V <= beta and
    pi(X0) in Y; when not proved, which bound failed and by how much."""
    numbers = (
        f"over the whole box h(pi(x)) >= {_g(h_low)} and V(x) <= {_g(v_up)} (beta = "
        f"{_g(beta)}), so B(x) + c >= {_g(b_plus_c)}"
    )
    if ok:
        return Words(START_BOX, "Theorem 2", numbers)
    failed = []
    for name, lo, hi, ylo, yhi in beyond:
        failed.append(
            f"pi(X0) is enclosed in {name} in [{_g(lo)}, {_g(hi)}], which is not proved inside "
            f"the workspace's [{_g(ylo)}, {_g(yhi)}]"
        )
    if v_up > beta:
        failed.append(
            f"sup V over X0 is bounded by {_g(v_up)}, above beta = {_g(beta)} by "
            f"{_g(v_up - beta)} (Omega_beta is not proved to hold the box)"
        )
    if b_plus_c < 0:
        failed.append(
            f"inf h(pi(x)) - sup V(x) / mu + c = {_g(h_low)} - {_g(v_up)} / {_g(mu)} + "
            f"{_g(c)} = {_g(b_plus_c)} < 0, short of B + c >= 0 by {_g(-b_plus_c)}"
        )
    return Words(
        START_BOX,
        "Theorem 2",
        "not proved for the whole box: "
        + "; ".join(failed)
        + f" ({numbers}); {_SMALLER}, or one whose velocities lie closer to the reduced-order "
        "surface psi(x) = kappa(pi(x)), tightens these bounds",
    )


def start_box_not_enclosed(what: str, reason: str) -> Words:
    return Words(
        START_BOX,
        "Theorem 2",
        f"{what} could not be enclosed over the start box X0 ({reason}); nothing is proved "
        f"about the box: {_SMALLER}, away from where the filter kappa is undefined, may be "
        "enclosed",
    )


def start_box_leaves_y(name: str, point: str, value, ylo, yhi, lo, hi) -> Words:
    """A point of X0 whose pi(x) lies outside Y."""
    return Words(
        START_BOX,
        "Theorem 2",
        f"the start box leaves the workspace Y: at x = {point} in X0, {name} = pi(x) is "
        f"{_g(value)}, outside Y's [{_g(ylo)}, {_g(yhi)}] (over X0, {name} ranges over "
        f"[{_g(lo)}, {_g(hi)}]); every bound of the proof holds over Y only: shrink or move "
        "the box inside Y, or enlarge the workspace",
    )


def start_box_leaves_omega(point: str, v_low, beta) -> Words:
    """A point of X0 where V > beta: the box leaves Omega_beta."""
    return Words(
        START_BOX,
        "Theorem 2",
        f"the start box leaves Omega_beta: at x = {point} in X0, V(x) >= {_g(v_low)} > beta = "
        f"{_g(beta)}, by {_g(v_low - beta)}; a smaller box, or velocities closer to the "
        "reduced-order surface psi(x) = kappa(pi(x)) (smaller tracking errors), lowers V; "
        "a larger beta needs wider declared coordinate bounds",
    )


def start_box_leaves_w(point: str, h_up, v_low, mu, c, b_up) -> Words:
    """A point of X0 where B + c < 0: the box leaves W."""
    v_text = "V(x) >= 0" if v_low is None or v_low <= 0 else f"V(x) >= {_g(v_low)}"
    return Words(
        START_BOX,
        "Theorem 2",
        f"the start box leaves W: at x = {point} in X0, h(pi(x)) <= {_g(h_up)} and {v_text}, "
        f"so B(x) + c <= {_g(h_up)} - V(x) / {_g(mu)} + {_g(c)} <= {_g(b_up)} < 0; shrink the "
        "box, or move it away from the unsafe set {h < 0} and towards the reduced-order "
        "surface psi(x) = kappa(pi(x))",
    )


def start_not_enclosed() -> Words:
    return Words("the start lies in W", "Theorem 2", "h(y0) or V(x0) could not be enclosed")


def start_in_w(ok: bool, inside_y: bool, y0, h_low, v0, beta, b_plus_c) -> Words:
    """B(x0) + c >= inf h(pi(x0)) - sup V(x0) / mu + c, and V(x0) <= beta."""
    detail = (
        f"h(pi(x0)) >= {float(h_low):.6g}, V(x0) <= {float(v0):.6g} (beta = {float(beta):.6g}), "
        f"B(x0) + c >= {float(b_plus_c):.6g}"
    )
    if not inside_y:
        detail = f"pi(x0) = {y0} lies outside the workspace Y; " + detail
    elif not ok:
        detail = (
            "the start lies outside W: "
            + detail
            + "; move the start, or start on the reduced-order surface (psi(x0) = kappa(pi(x0)))"
        )
    return Words(_START, "Theorem 2", detail)


def start_in_obstacle(h_up, c, y0, undefined_filter: str) -> Words:
    """The start is provably outside W whatever V(x0): h(pi(x0)) + c < 0."""
    return Words(
        _START,
        "Theorem 2",
        f"the start lies outside W: h(pi(x0)) <= {float(h_up):.6g} and c = {float(c):.6g}, so "
        f"B(x0) + c <= h(pi(x0)) + c = {float(h_up) + float(c):.6g} < 0 whatever V(x0) is "
        f"(pi(x0) = {y0}){undefined_filter}; move the start out of the obstacle",
    )


def filter_undefined_at(b0: str) -> str:
    return (
        f"; there L_g h = 0 and b = {b0} >= 0: no input meets the ISSf condition and the "
        "filter is undefined"
    )


# the shared stages
def interface_synthesis(reason: str) -> Words:
    return Words("the requested interface synthesis applies", "Definition 1 (interface k)", reason)


def route_available(declared: str, available: bool, names: tuple[str, ...]) -> Words:
    listed = ", ".join(names[:-1]) + f" or {names[-1]}"
    detail = (
        "" if available else (f"route '{declared}' is not implemented yet; use route: {listed}")
    )
    return Words(
        f"certificate route '{declared}' is available", "docs/method.md, section 3", detail
    )


def smooth_filter(kind: str, smooth: bool) -> Words:
    detail = (
        f"{kind} filter"
        if smooth
        else "the QP filter is only Lipschitz: V built from it is not C^1 and r_ff is "
        "discontinuous; choose softplus, gaussian, sontag or half_sontag"
    )
    return Words(
        "the ROM filter kappa is C^1 (so V is C^1, Definition 1)",
        "Definition 1; docs/method.md, section 2",
        detail,
    )


def sigma_allowed(d_zero: bool) -> Words:
    detail = (
        "d = 0 proved symbolically"
        if d_zero
        else "sigma is omitted but d is not proved zero: declare safety.sigma"
    )
    return Words(
        "sigma may be omitted only when d = 0 is proved", "eq. (issf-rom), Theorem 2", detail
    )


# the routes' stages
def error_dynamics_refused(form: str, route: str, reason: str) -> Words:
    return Words(form, f"docs/method.md, section 3 ({route} route)", reason)


def error_dynamics(form: str, names, w_kind: str, phi_text: str | None) -> Words:
    detail = f"z = ({', '.join(names)}), w = {w_kind}"
    if phi_text is not None:
        shown_phi = phi_text if len(phi_text) <= 400 else phi_text[:400] + " ... (truncated)"
        detail += f", phi = {shown_phi}"
    return Words(form + " and psi(x) - r = C z", "docs/method.md, section 3", detail)


def decay_above_alpha(top: float, alpha: float, eig: float) -> Words:
    """The fastest decay this route's V can have does not exceed alpha (the failure's words:
    a limit of the route's form of V, not a theorem about the problem)."""
    if eig >= 0:
        detail = (
            f"the tracking loop's linear part is not stable: max Re eig(A) = {eig:.6g} >= 0, "
            "so no quadratic V = z'Pz decays along it; stabilising interface gains would "
            "change that"
        )
    else:
        detail = (
            f"with this route's V = z'Pz and a constant decay rate, lambda is at most "
            f"-2 max Re eig(A) = {top:.6g}, which does not exceed alpha = {alpha:.6g}, so the "
            "gain condition lambda >= alpha + eps mu/(4 rho) is beyond this route's reach; "
            "Theorem 2 with D = Omega_beta also allows trading decay for offset, which this "
            "route does not try; lower alpha or speed up the tracking loop to certify here"
        )
    return Words(
        "the tracking loop decays faster than alpha (lambda in (alpha, -2 max Re eig A))",
        "eq. (gain-conditions)",
        detail + " (floating-point eigenvalues of the exact A)",
    )


def sector_norm(L, how: str, sound_L: bool, w_bound, L_w, how_w: str) -> Words:
    """||phi|| <= L ||z|| (+ L_w ||w||) on the domain (the S-procedure's sector)."""
    statement = "||phi(z)|| <= L ||z|| on the domain D = {|z_i| <= bound_i}"
    detail = f"L = {L:.6g} ({how})" if sound_L else f"L {how}"
    if how_w is not None:  # phi depends on w: the joint sector
        statement = (
            "||phi(z, w)|| <= L ||z|| + L_w ||w|| on D x {|w_i| <= w_bound} "
            f"(w_bound = {float(w_bound):.6g})"
        )
        detail += f"; L_w = {L_w:.6g} ({how_w})"
    return Words(statement, "docs/method.md, section 3 (S-procedure)", detail)


def sector_rows(count: int, largest: float, loosest: float | None, missing) -> Words:
    """|phi_i| <= sum_j L_ij |z_j| + sum_k Lw_ik |w_k|: every entry a sound bound."""
    if missing:
        detail = f"entries not bounded: {', '.join(map(str, missing[:5]))}"
    else:
        detail = f"{count} entries bounded, largest {largest:.6g}"
        if loosest is not None:
            detail += f"; loosest upper/sampled ratio {loosest:.3g}"
    return Words(
        "|phi_i| <= sum_j L_ij |z_j| + sum_k Lw_ik |w_k| on the domain (every entry a sound "
        "bound of |d phi_i / d(z, w)_j|)",
        "docs/method.md, section 3 (S-procedure, one multiplier per row)",
        detail,
    )


def no_checked_answer(samples: int, why: str) -> Words:
    return Words(
        "the decay LMI holds (Vdot <= -lambda V + gamma ||w||^2)",
        "eq. (lyap2)",
        f"no solver answer at any of {samples} decay rates passed the exact check{why}",
    )


def sector_too_large(lam: float, scale: float | None, L: float, L_w, rows: bool) -> str:
    """The clashing numbers of a failed sector LMI (``scale``: the largest fraction of the
    sound bounds that passes; None: not even a vanishing one)."""
    if scale is None:
        return f"; even a vanishing sector bound fails at lambda = {lam:.4g}"
    if rows:
        return (
            f"; at lambda = {lam:.4g} the row-wise sector LMI passes only with every bound "
            f"L_ij scaled by {scale:.3g} (the largest, {L:.4g}, would have to be "
            f"{scale * L:.4g}): shrink the domain D (and the disturbance box), or speed up "
            "the tracking loop"
        )
    limit = f"L <= {scale * L:.4g}" + ("" if L_w is None else f", L_w <= {scale * L_w:.4g}")
    return (
        f"; at lambda = {lam:.4g} the sector LMI passes only up to {limit}, while the sound "
        f"bound is L = {L:.4g}"
        + ("" if L_w is None else f", L_w = {L_w:.4g}")
        + f" ({1 / scale:.3g} times too large): shrink the domain D (and the disturbance box), "
        "or speed up the tracking loop"
    )


# eqs. (lyap1)-(lyap2) of a simulation function
def decay_lmi(form: str, solver: str, margin, spread=0) -> Words:
    """The decay LMI that was checked exactly (``form``: plain, sector, row-wise, joint)."""
    return Words(
        form,
        "eq. (lyap2): Vdot <= -lambda V + gamma ||w||^2",
        f"answered by {solver}; exact check: <= -{float(margin):.3g} I" + enclosure(spread),
    )


def lmi_lyap1(margin, spread=0) -> Words:
    return Words(
        "P - rho C'C >= 0 (V >= rho ||psi - kappa||^2)",
        "eq. (lyap1)",
        f"exact check: >= {float(margin):.3g} I" + enclosure(spread),
    )


def enclosure(spread) -> str:
    """How an exact check covered irrational matrix entries (nothing when there were none)."""
    if not spread:
        return ""
    return (
        f", for every matrix within {float(spread):.1e} (spectral norm) of the rational "
        "enclosure of the irrational entries (interval evaluation, rounded outward)"
    )


def sos_decay(degree: int, answered: str, methods: str, margin) -> Words:
    return Words(
        "-dV/dz (f(z) + E w) - lambda V + gamma ||w||^2 - sum_i s_i (b_i^2 - z_i^2) is SOS in "
        f"(z, w), every s_i SOS (V of degree {degree})",
        "eq. (lyap2): Vdot <= -lambda V + gamma ||w||^2 on D",
        f"{answered}; exact Gram checks ({methods}), lambda_min >= {float(margin):.3g}",
    )


def sos_lyap1(method: str, margin) -> Words:
    return Words(
        "V - z'P z is SOS and P - rho C'C >= 0 (V >= rho ||psi - kappa||^2)",
        "eq. (lyap1)",
        f"exact Gram check of V - z'Pz ({method}); P - rho C'C >= {float(margin):.3g} I",
    )


# the empirical route (the paper's Remark)
def black_box_missing() -> Words:
    return Words(
        "the black-box interface is given on the command line",
        "Definition 1",
        "pass --interface module:function",
    )


def empirical_coordinates_missing() -> Words:
    return Words(
        "the empirical route needs bounded error coordinates",
        "docs/method.md, section 3",
        "declare certificate.error_coordinates with bounds",
    )


def empirical_output_not_linear() -> Words:
    return Words(
        "psi(x) - r = C z",
        "eq. (lyap1)",
        "psi - r is not a linear function of the error coordinates",
    )


def empirical_lyap1() -> Words:
    return Words(
        "P - rho C'C >= 0 with P = I, rho = 1",
        "eq. (lyap1)",
        "C selects tracking-error coordinates",
    )


def fitted_decay(runs: int, samples: int, horizon: float, lam, iota, decay, confidence) -> Words:
    return Words(
        "Vdot <= -lambda V + iota along the simulated runs (V = ||z||^2)",
        "eq. (lyap2)",
        f"{runs} runs, {samples} samples, {horizon:g} s each: lambda = {float(lam):.6g} with "
        f"iota = {float(iota):.3g}; the decay estimate (iota ~ 0) is {decay:.6g}, 90% "
        f"bootstrap interval [{confidence[0]:.6g}, {confidence[1]:.6g}]",
    )


def fitted_beta(beta, iota_over_lambda) -> Words:
    return Words(
        "beta > iota / lambda",
        "Definition 1",
        f"beta = {float(beta):.6g}, iota/lambda = {float(iota_over_lambda):.6g}",
    )


def left_workspace(left: int, runs: int) -> str | None:
    """The validation runs that left the workspace Y (the guarantee's scope), or None."""
    if runs <= 0 or left <= 0:
        return None
    return (
        f"{left} of {runs} simulated runs left the workspace Y and were stopped there: the "
        "guarantee holds only while pi(x) stays in Y, so after leaving it the certificate "
        "says nothing about those runs"
    )


def nominal_line(nominal) -> str | None:
    """Where the nominal run went: left Y, reached its goal, or ended short of it."""
    if nominal is None:
        return None
    if nominal.left_workspace:
        return (
            f"the nominal run left the workspace Y at t = {nominal.left_at:.4g} s (at y = "
            f"{_point(nominal.end)}): the guarantee says nothing after that"
        )
    if nominal.reached_goal:
        return f"the nominal run reached its goal inside Y at t = {nominal.reached_at:.4g} s"
    if nominal.goal is not None:
        return (
            f"the nominal run stayed in Y but ended {nominal.goal_distance:.4g} from its goal "
            f"{_point(nominal.goal)} after {nominal.horizon:.4g} s (tolerance "
            f"{nominal.goal_tolerance:.4g})"
        )
    return f"the nominal run stayed in Y for {nominal.horizon:.4g} s (no goal declared)"


def _point(values) -> str:
    return "(" + ", ".join(f"{float(v):.4g}" for v in values) + ")"


def validation_lines(validation) -> list[str]:
    """What the validation record says a reader must see beside the verdict: a skipped
    validation, the runs that left Y, or the runs and that none violated a bound."""
    if validation is None:
        return []
    if validation.skipped:
        return [f"validation skipped: {validation.skipped}"]
    lines = []
    nominal = nominal_line(validation.nominal)
    if nominal is not None:
        warn = validation.nominal.left_workspace or validation.nominal.reached_goal is False
        lines.append(("warning: " if warn else "") + nominal)
    left = left_workspace(validation.left_workspace, validation.runs)
    if left is not None:
        lines.append(f"warning: {left}")
    if validation.runs > 0 and not validation.violations:
        lines.append(
            f"validation: {validation.runs} simulated runs, no violation beyond the tolerance "
            "(evidence: it can refute, never prove)"
        )
    return lines


# ------------------------------------------------------------- scope, strength, the verdict
#: The scope when Y is not proved invariant (the reason follows in parentheses).
SCOPE_WHILE_IN_Y = (
    "for every start state in W = {B + c >= 0} intersected with Omega_beta, for as long as "
    "pi(x(t)) stays in the workspace box Y"
)

#: The scope when the first-exit argument proves that pi(x(t)) never leaves Y.
SCOPE_INVARIANT = (
    "for every start state in W = {B + c >= 0} intersected with Omega_beta, for all t >= 0: "
    "pi(x(t)) never leaves the workspace box Y (the combined h is below -c on the boundary "
    "of Y, proved by interval arithmetic; first-exit argument)"
)


def _minus_c(c) -> str:
    """'-c = -X' (c rounded up), or '0' when c = 0."""
    c = Fraction(c)
    return "0 (c = 0)" if c == 0 else f"-c = -{_shown(round_up(c))}"


def _face(face) -> str:
    return f"{face.name} = {float(face.value):.6g}"


def scope_sentence(invariance) -> str:
    """The guarantee's scope: for all time when Y is proved invariant, else while pi(x) is
    in Y, with the face and the numbers that kept the proof from closing."""
    if invariance is None:
        return SCOPE_WHILE_IN_Y
    if invariance.proved:
        return SCOPE_INVARIANT
    worst = invariance.worst
    bound = "could not be bounded" if worst.sup_h is None else f"reaches up to {worst.sup_h:.6g}"
    return (
        f"{SCOPE_WHILE_IN_Y} (not proved to stay in Y: on the face {_face(worst)} the combined "
        f"h {bound}, not below {_minus_c(invariance.c)}; constraints that make h "
        "negative on the boundary of Y, such as its faces a margin inside Y, would prove it)"
    )


def workspace_invariance(invariance) -> Words:
    """sup of the combined h over every face of Y is below -c (first-exit argument)."""
    worst = invariance.worst
    return Words(
        "pi(x(t)) never leaves the workspace Y: the combined h is below -c on its boundary",
        "Theorem 2 (its bounds hold on Y) and a first-exit-time argument",
        f"largest interval bound of h over the {len(invariance.faces)} faces of Y: "
        f"{worst.sup_h:.6g} (face {_face(worst)}) < {_minus_c(invariance.c)}; at "
        "a first exit from Y the guarantee would still hold there, which h < -c forbids",
    )


def _depth_text(d) -> str:
    return f"'{d.name}', depth {float(d.depth_lower):.6g}"


def _clearance_text(d) -> str:
    k = d.clearance
    if k is None:
        return ""
    if k.clearance_radius is None:
        return f"; c reaches the centre of '{d.name}' (radius {k.radius:.6g})"
    return f"; '{d.name}' keeps a clearance radius {k.clearance_radius:.6g} of its {k.radius:.6g}"


def strength_clause(strength) -> str:
    """The strength level and the numbers behind it, for the status sentence."""
    level, c = strength.level, _shown(round_up(Fraction(strength.c)))
    deep = [d for d in strength.constraints if d.depth_lower > 0]
    if level == "vacuous":
        top = max(strength.constraints, key=lambda d: d.depth_lower)
        return (
            f"vacuous: c = {c} is at least the depth of every constraint over Y (the deepest "
            f"is {_depth_text(top)}), so h >= -c holds on all of Y and the guarantee says "
            "nothing"
        )
    if level == "weak":
        hit = min(deep, key=lambda d: d.depth_lower)
        return (
            f"weak: c = {c} is at least half the depth of constraint {_depth_text(hit)} over "
            f"Y{_clearance_text(hit)}"
        )
    low = min(deep, key=lambda d: d.depth_lower)
    if Fraction(strength.c) == 0:
        return (
            f"strong: no inflation, c = 0, and every constraint reaches below 0 in Y (the "
            f"shallowest is {_depth_text(low)})"
        )
    return (
        f"strong: c = {c} is below half the depth over Y of every constraint (the shallowest "
        f"is {_depth_text(low)}){_clearance_text(low)}"
    )


def _outside_y(validation, invariant: bool) -> str:
    """The sentence on runs that left Y (never when Y is proved invariant)."""
    if invariant or validation is None or validation.runs <= 0:
        return ""
    nominal = validation.nominal
    left = validation.left_workspace
    if nominal is not None and nominal.left_workspace:
        return (
            f" The nominal run left the workspace Y at t = {nominal.left_at:.4g} s and "
            f"{left} of {validation.runs} validation runs left it: after leaving Y the "
            "guarantee says nothing."
        )
    if left:
        return (
            f" {left} of {validation.runs} simulated runs left the workspace Y, after which "
            "the guarantee says nothing."
        )
    return ""


def certified_sentence(strength, validation, invariant: bool) -> str:
    """The status sentence of a certified certificate: strength first, then the proof, then
    what the simulations saw of the scope."""
    head = "Certified" if strength is None else f"Certified ({strength_clause(strength)})"
    return (
        f"{head}. Every condition holds and was proved (symbolic, exact check of the solver's "
        "answer, or interval arithmetic)." + _outside_y(validation, invariant)
    )


def not_certified_sentence(route: str, failing, sampled) -> str:
    """A negative verdict: what this route could not establish, never a theorem about the
    problem."""
    parts = []
    if failing:
        parts.append("; ".join(f"{c.title} fails ({c.detail})" for c in failing))
    if sampled:
        parts.append("only sampled, not proved: " + ", ".join(c.title for c in sampled))
    return f"Not certified by route {route}, because: " + " | ".join(parts) + "."

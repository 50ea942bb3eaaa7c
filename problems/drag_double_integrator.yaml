# A cart on a line whose position drifts with the square of its speed, tracked by a
# single integrator: the discrepancy d depends on a FOM state that pi does not read.
#
# Where it comes from: the paper's framework (Cohen et al., "Safety-Critical Controller
# Synthesis with Reduced-Order Models", Sections III-IV) with a non-exact ROM, like
# problems/current_drift.yaml, except that here d depends on the velocity, not on the
# projected position. docs/method.md, section 4: delta = sup over Omega_beta of ||d||.
# FOM: position p, velocity v, acceleration input a:
#   p' = v + cd v^2,  v' = a.
# The speed-squared term is an unmodelled velocity-dependent drift (a slip or odometry
# scale error that grows with speed; it is the simplest d that reads v).
# ROM: y = pi(x) = p, vr = psi(x) = v, ydot = vr (a single integrator).
# Hand derivation of d (eq. true-reduced-order-model):
#   (dpi/dx) F = v + cd v^2,  f(pi) + g(pi) psi = v,  so d(x) = cd v^2.
# d reads v, which pi does not: with the error coordinate e = v - r, r = kappa(y), the
# FOM state is x = Phi(y, e, r) = (y, kappa(y) + e), so d = cd (kappa(y) + e)^2, and delta
# is bounded over y in Y_cbar and e in {P e^2 <= beta_cap} (romsynth.bounds' exact
# rational ellipsoid map), where beta_cap caps the level beta that the fixed point may
# choose afterwards (beta <= beta_cap is a condition of the certificate). Analytically
#   delta = cd (sup_{Y_cbar} |kappa| + sqrt(beta_cap / P))^2,
# attained at the far end y = -0.5 of the workspace, where kappa = 0.4099 m/s.
# Interface: u = -K (v - r) + r_ff, with r_ff = J_kappa(y) psi(x) the feed-forward of r
# along the ideal ROM; then e' = -K e - J_kappa d, so w = J_kappa d (kind jkd) and
# wbar = sup ||J_kappa|| delta = A2 delta.
# Safety: a blocked interval [1.5, 2.5] (a one-dimensional disc, h = (y - 2)^2 - 0.25)
# just behind the goal yg = 1.2 (start.goal): the cart drives up to 0.3 m before the
# interval and stops there (kappa = 0.410, 0.289, 0.044, -0.005, -0.091 m/s at y = -0.5,
# 0, 1, 1.2, 1.5; the nominal run is within the 6 cm goal tolerance after 13.6 s and 2.8 cm
# from the goal at 20 s: start.horizon = 20). Its centre y = 2, where L_g h = 0, lies in
# the workspace, outside every region Y_cbar.
# Why the goal is not behind the interval any more: with the goal yg = 3 (outside Y, behind
# a blocked interval that a line cannot go around) the nominal run could never reach its
# goal; it settled at y = 1.36 in front of the interval.
# Filter tau = 0.001: the half-Sontag correction tau ||L_g h||^3 / (4 |N|) does not vanish
# away from the interval (it grows with the distance from its centre); with tau = 0.02 it
# is 0.08 m/s near y = 1 and would hold the cart 0.37 m short of the goal 1.2 (kappa(0) =
# 0.14); with tau = 0.001 the cart stops 2 cm short of it.
#
# Result (romsynth certify: about 25 s with validation): certified, c = 0.00336 (h >= -c:
# at most 3.4 mm into the interval), lambda = 8.73, mu = 1.55, gamma = 0.138,
# A2 = 0.854, cbar = 0.00353. beta_cap = 2.63e-4 = 2 x V(x0) (V(x0) = 1.31e-4 =
# (0.3 - kappa(0))^2: the smallest level that holds the start, times the safety factor 2;
# the fixed point alone needs only beta > iota/lambda = 3.8e-6); delta = 0.01826 sound,
# the analytic 0.1 (0.4099 + sqrt(beta_cap / P) = 0.0162)^2 = 0.01816. c is dominated
# by sigma delta^2 / 4 = 0.0033 (iota/mu = 0.00002): c scales like delta^2.
# (With the goal yg = 3 and tau = 0.02: c = 0.0175, delta = 0.0417, kappa(-0.5) = 0.4956,
# V(x0) = 0.0111.)
# Validation (25 runs and a falsifier): no run leaves Y, the worst h + c = 0.054 > 0.
# Box bound: with one error coordinate the ellipsoid {P e^2 <= beta_cap} is an interval,
# its own bounding box, so the bound over the box |e| <= sqrt(beta_cap (P^-1)_11) has the
# same supremum and gives the same c: it certifies equally. The ellipsoid gains
# only when d depends on two or more error coordinates (the box then adds its corners).
# What does not certify: cd = 1 (delta = 0.417, c = 1.76 > cbar); cd = 10 without the
# coordinate bound (no beta_cap closes: the fixed point's need grows faster than the cap).
# Why these gains: epsilon and sigma enter b as (1/eps + 1/sigma) ||grad h||^2 =
# 0.3 (y - 2)^2, below alpha h, so the filter lets the cart approach (with sigma = 10 and
# tau = 0.1, kappa < 0 on the whole approach; with sigma = 40 and tau = 0.1, kappa(0) =
# 0.06 for the old goal 3: the half-Sontag smoothing is large far from the interval); sigma
# costs sigma delta^2 / 4 in c, which the small delta keeps at 0.0034.
# sigma must be declared (d = 0 is not true here).
name: drag_double_integrator
description: Line double integrator with a speed-squared position drift (d depends on v), one blocked interval.

parameters:
  cd: 0.1       # drift coefficient, s/m: d = cd v^2 = 0.1 m/s at v = 1 m/s
  K: 8          # velocity-tracking gain, 1/s: decay rates up to 2K = 16 (as current_drift)
  xo: 2         # obstacle centre (m)
  ro: 0.5       # obstacle half-width (m): the blocked interval [1.5, 2.5]
  yg: 1.2       # the goal, 0.3 m before the obstacle (m)
  kg: 0.25      # desired-controller gain, 1/s: |kappa_d| <= 0.425 m/s on the workspace

fom:
  states: [p, v]
  inputs: [a]
  dynamics: [v + cd*v**2, a]

rom:
  states: [y]
  inputs: [vr]
  state_projection: [p]       # pi(x)
  control_projection: [v]     # psi(x)
  drift: [0]                  # f(y)
  actuation: [[1]]            # g(y)

safety:
  constraints:
    - name: block
      h: (y - xo)**2 - ro**2
  desired: [kg*(yg - y)]        # kappa_d(y)
  filter: {kind: half_sontag, tau: 0.001}   # tau = 0.02 stops the cart 0.37 m short (above)
  alpha: 1
  epsilon: 20     # as current_drift: (1/eps) ||L_g h||^2 = 0.2 (y - 2)^2
  sigma: 40       # the ISSf term (1/sigma) ||grad h||^2 = 0.1 (y - 2)^2; c carries sigma delta^2/4

interface:
  reference: [r]                # r = kappa(pi(x))
  feedforward: [r_ff]           # r_ff = J_kappa(y) (f(y) + g(y) psi(x))
  control: [-K*(v - r) + r_ff]

start:
  point: [0, 0.3]   # 1.5 m before the interval, 0.3 m/s (kappa(0) = 0.2885: V(x0) = 1.31e-4)
  goal: [yg]
  horizon: 20       # s: the run is inside the goal tolerance after 13.6 s

units: {t: s, y: m, p: m, v: m/s}

certificate:
  route: lmi
  workspace: {y: [-0.5, 2.5]}
  error_coordinates:
    - {name: e, expr: v - r, bound: 0.5}   # |v - kappa| <= 0.5 m/s: beta_max = 0.25 P
  mu: auto

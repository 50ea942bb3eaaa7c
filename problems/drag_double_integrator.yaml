# A cart on a line whose position drifts with the square of its speed, tracked by a
# single integrator: the discrepancy d depends on a FOM state that pi does not read.
#
# Where it comes from: the paper's framework (Cohen et al., "Safety-Critical Controller
# Synthesis with Reduced-Order Models", Sections III-IV) with a non-exact ROM, like
# problems/current_drift.yaml, except that here d depends on the velocity, not on the
# projected position. Certification doc, section 4: delta = sup over Omega_beta of ||d||.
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
# attained at the far end y = -0.5 of the workspace, where kappa = 0.4956 m/s.
# Interface: u = -K (v - r) + r_ff, with r_ff = J_kappa(y) psi(x) the feed-forward of r
# along the ideal ROM; then e' = -K e - J_kappa d, so w = J_kappa d (kind jkd) and
# wbar = sup ||J_kappa|| delta = A2 delta.
# Safety: a blocked interval [1.5, 2.5] (a one-dimensional disc, h = (y - 2)^2 - 0.25) in
# front of the goal yg = 3: the filter stops the cart before it (kappa = 0.496, 0.405,
# 0.165, -0.086 m/s at y = -0.5, 0, 1, 1.5; it settles near y = 1.35). Its centre y = 2,
# where L_g h = 0, lies in the workspace, outside every region Y_cbar.
#
# Result (romsynth certify: about 7 s, then validation): certified, c = 0.0175 (h >= -c:
# at most 1.8 cm into the interval), lambda = 8.73, mu = 1.55, gamma = 0.138,
# A2 = 0.840, cbar = 0.0185. beta_cap = 0.022205 = 2 x V(x0) (V(x0) = 0.0111: the smallest
# level that holds the start, times the safety factor 2; the fixed point alone needs only
# beta > iota/lambda = 1.9e-5); delta = 0.04172 sound, 0.041548 sampled (ratio 1.004),
# the analytic 0.1 (0.4956 + sqrt(beta_cap / P) = 0.1490)^2 = 0.041548. c is dominated
# by sigma delta^2 / 4 = 0.0174 (iota/mu = 0.0001): c scales like delta^2.
# With the largest level inside the bound |e| <= 0.5 (beta_cap = 0.25) delta would be
# 0.0998 and c = 0.101: that certifies too, but the smaller cap closes with a smaller c.
# Validation (25 runs and a falsifier): the deepest run reaches h = -0.0117 >= -c.
# Box bound: with one error coordinate the ellipsoid {P e^2 <= beta_cap} is an interval,
# its own bounding box, so the bound over the box |e| <= sqrt(beta_cap (P^-1)_11) is the
# same 0.04172 and gives the same c = 0.0175: it certifies equally. The ellipsoid gains
# only when d depends on two or more error coordinates (the box then adds its corners).
# What does not certify: cd = 1 (delta = 0.417, c = 1.76 > cbar); cd = 10 without the
# coordinate bound (no beta_cap closes: the fixed point's need grows faster than the cap).
# Why these gains: epsilon and sigma enter b as (1/eps + 1/sigma) ||grad h||^2 =
# 0.3 (y - 2)^2, below alpha h, so the filter lets the cart approach (with sigma = 10 and
# tau = 0.1, kappa < 0 on the whole approach; with sigma = 40 and tau = 0.1, kappa(0) =
# 0.06: the half-Sontag smoothing tau ||L_g h||^4 is large far from the interval); sigma
# costs sigma delta^2 / 4 in c, which the small delta keeps at 0.017.
# sigma must be declared (d = 0 is not true here).
name: drag_double_integrator
description: Line double integrator with a speed-squared position drift (d depends on v), one blocked interval.

parameters:
  cd: 0.1       # drift coefficient, s/m: d = cd v^2 = 0.1 m/s at v = 1 m/s
  K: 8          # velocity-tracking gain, 1/s: decay rates up to 2K = 16 (as current_drift)
  xo: 2         # obstacle centre (m)
  ro: 0.5       # obstacle half-width (m): the blocked interval [1.5, 2.5]
  yg: 3         # the goal, behind the obstacle (m)
  kg: 0.25      # desired-controller gain, 1/s: |kappa_d| <= 0.875 m/s on the workspace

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
  filter: {kind: half_sontag, tau: 0.02}   # tau = 0.1: kappa(0) = 0.06 (see above)
  alpha: 1
  epsilon: 20     # as current_drift: (1/eps) ||L_g h||^2 = 0.2 (y - 2)^2
  sigma: 40       # the ISSf term (1/sigma) ||grad h||^2 = 0.1 (y - 2)^2; c carries sigma delta^2/4

interface:
  reference: [r]                # r = kappa(pi(x))
  feedforward: [r_ff]           # r_ff = J_kappa(y) (f(y) + g(y) psi(x))
  control: [-K*(v - r) + r_ff]

start:
  point: [0, 0.3]   # 1.5 m before the interval, 0.3 m/s (kappa(0) = 0.405: V(x0) = 0.0111)

certificate:
  route: lmi
  workspace: {y: [-0.5, 2.5]}
  error_coordinates:
    - {name: e, expr: v - r, bound: 0.5}   # |v - kappa| <= 0.5 m/s: beta_max = 0.25 P
  mu: auto

# The double integrator of problems/double_integrator.yaml with the faces of the workspace
# Y as four further constraints: certified safety then also keeps pi(x) inside Y.
#   romsynth certify problems/variants/double_integrator_walls.yaml --out reports/di_walls
#
# Where it comes from: problems/double_integrator.yaml (same FOM, ROM, interface, disc,
# desired controller, filter and goal; the start moves onto the reduced-order surface).
# The guarantee h(pi(x(t))) >= -c holds only while pi(x(t)) stays in Y; here each face of
# Y = [ylo, yhi] x [zlo, zhi] is a constraint placed a margin m inside it, e.g.
# wall_left: y1 - (ylo + m) >= 0, and the five are
# combined by log-sum-exp, h = -(1/k) log(sum_i exp(-k h_i)) <= min_i h_i. On the boundary
# of Y one face constraint equals -m, so the composed h <= -m < -c there: a run that keeps
# h >= -c cannot reach the boundary of Y, and the guarantee covers the whole run.
# Design: m = 0.3 m and sharpness k = 8 1/m: the undercut log(5)/k = 0.20 is below m, the
# start (0, 0.2) and the goal (4, 0.3) both have h = 0.70 (the nearest face, 0.7 m away,
# is the smallest h_i there), and the composition's saddles (between the disc and the
# faces; romsynth inspect lists six) all lie in the safe set with b < 0, so kappa = kappa_d
# there and the filter is defined on Y_c. The face constraints are linear (metres,
# ||grad h_i|| = 1), the disc quadratic (m^2) as in the base file; the composed h is smooth.
# Filter: half_sontag tau = 0.001 as in the base file (its far-field correction
# ~ tau ||L_g h||^3 / (4 |N|) is then below 1 cm/s at the goal).
# Start: on the reduced-order surface, v0 = kappa(0, 0.2) = (2, 0.05) (the base file's
# v0 = (0.5, 0) has V(x0) = 2.25 > mu h(x0) = 1.4 x 0.70 here: outside W, because the left
# wall makes h(x0) = 0.70 instead of the disc's 3.79).
# Measured (romsynth certify, 32 s): certified, c = 0 (d = 0, iota = 0), lambda = 8.0,
# mu = 1.40, beta = 4; the composed h on a 20001-point grid over each face of Y has
# max = -0.3000 (every face), i.e. 0.30 below -c; the nominal run is within the goal
# tolerance after 7.4 s and 1 mm from the goal at 20 s; validation: 25 runs and a
# falsifier, no violation (worst h + c = 0.021) and no run leaves Y (the base file: 0 of
# 25 with tau = 0.001, 22 of 25 with tau = 0.1). For a non-exact ROM (c > 0) m must exceed c.
name: double_integrator_walls
description: Planar double integrator, one disc obstacle and the four faces of Y as walls (log-sum-exp).

parameters:
  K: 4            # velocity-tracking gain of the interface, 1/s
  xo: 2           # obstacle centre (m)
  yo: 0
  ro: 0.5         # obstacle radius (m)
  xg: 4           # goal (m)
  yg: 0.3
  kg: 0.5         # desired-controller gain, 1/s
  ylo: -1         # workspace Y = [ylo, yhi] x [zlo, zhi] (m)
  yhi: 5
  zlo: -2.5
  zhi: 2.5
  m: 0.3          # margin of each wall inside its face of Y (m)
  k: 8            # log-sum-exp sharpness (1/m): undercut log(5)/k = 0.20 m

fom:
  states: [px, py, vx, vy]
  inputs: [ax, ay]
  dynamics: [vx, vy, ax, ay]

rom:
  states: [y1, y2]
  inputs: [v1, v2]
  state_projection: [px, py]        # pi(x)
  control_projection: [vx, vy]      # psi(x)
  drift: [0, 0]                     # f(y)
  actuation: [[1, 0], [0, 1]]       # g(y)

safety:
  constraints:
    - {name: disc, h: (y1 - xo)**2 + (y2 - yo)**2 - ro**2}
    - {name: wall_left, h: y1 - (ylo + m)}
    - {name: wall_right, h: (yhi - m) - y1}
    - {name: wall_bottom, h: y2 - (zlo + m)}
    - {name: wall_top, h: (zhi - m) - y2}
  combine: {method: log_sum_exp, sharpness: k}
  desired: [kg*(xg - y1), kg*(yg - y2)]   # kappa_d(y)
  filter: {kind: half_sontag, tau: 0.001}
  alpha: 1
  epsilon: 20
  # sigma omitted: d = 0 is proved (pi and psi read the state directly)

interface:
  reference: [r1, r2]          # r = kappa(pi(x))
  feedforward: [r1_ff, r2_ff]  # r_ff = J_kappa(y) (f(y) + g(y) psi(x))
  control: [-K*(vx - r1) + r1_ff, -K*(vy - r2) + r2_ff]

start:
  point: [0, 0.2, 2, 0.05]          # on the reduced-order surface: psi(x0) = kappa(pi(x0))
  goal: [xg, yg]

units: {t: s, y1: m, y2: m, px: m, py: m, vx: m/s, vy: m/s}

certificate:
  route: lmi
  workspace: {y1: [ylo, yhi], y2: [zlo, zhi]}
  error_coordinates:
    - {name: e1, expr: vx - r1, bound: 2}
    - {name: e2, expr: vy - r2, bound: 2}
  mu: auto

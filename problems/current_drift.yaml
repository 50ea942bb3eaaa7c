# A boat in a cross current: a double integrator whose position is also carried by an
# unmodelled drift field, so the single-integrator ROM is NOT exact.
#
# Where it comes from: the paper's ROM (eq. true-reduced-order-model) with d != 0, the
# case that Theorem 2's inflation term sigma delta^2 / 4 is for.
# FOM: position (px, py), water-relative velocity (vx, vy), thrust (ax, ay):
#   px' = vx + c0 sin(py / lc),  py' = vy,  vx' = ax,  vy' = ay.
# ROM: y = (px, py), v = psi(x) = (vx, vy), ydot = v (the current is not modelled).
# Hand derivation of d (eq. true-reduced-order-model):
#   (dpi/dx) F = (vx + c0 sin(py / lc), vy),  f(pi) + g(pi) psi = (vx, vy),
#   so d = (c0 sin(py / lc), 0) with c0 = 0.1 m/s and lc = 2 m:
#   d(x) = (sin(py/2)/10, 0), and delta = sup ||d|| <= c0 = 0.1 m/s.
# sigma must be declared (d = 0 is not true here).
# Goal: the nominal run from the start reaches the goal (4, 0.3) (start.goal) after about
# 14 s (kg = 0.25 is slow: start.horizon = 30) and is at (4.064, 0.302) at 30 s, inside
# Y: the current pushes it 6 cm down-stream (kappa_d balances c0 sin(0.15) = 0.015 m/s
# with 0.25 (y1 - 4)); the filter's smoothing adds 0.5 cm.
# Filter: half_sontag tau = 0.0001. Its correction tau ||L_g h||^3/(4|N|) does not vanish far
# from the disc (it grows linearly with the distance from the centre, and the sigma term
# makes |N| smaller here): with tau = 0.1 the filtered ROM had no equilibrium near the goal
# and the nominal run left Y through y2 = 2.5 after 8 s (24 of 25 validation runs left Y).
# With tau = 0.0001 c is unchanged (0.0242 against 0.0243) and no validation run leaves Y;
# tau = 0.001 gives the same c but stops the run 11 cm from the goal (5 cm of smoothing).
name: current_drift
description: Double integrator in a cross current; the ROM is not exact (d != 0).

parameters:
  c0: 0.1      # current speed, m/s
  lc: 2        # current length scale, m
  K: 8         # velocity-tracking gain, 1/s (with K = 4 no certificate closed: c ~ 0.14 > cbar)
  xo: 2
  yo: 0
  ro: 0.5
  xg: 4
  yg: 0.3
  kg: 0.25     # desired-controller gain, 1/s (0.5 gave a closest miss c = 0.116 > cbar)

fom:
  states: [px, py, vx, vy]
  inputs: [ax, ay]
  dynamics: [vx + c0*sin(py/lc), vy, ax, ay]

rom:
  states: [y1, y2]
  inputs: [v1, v2]
  state_projection: [px, py]
  control_projection: [vx, vy]
  drift: [0, 0]
  actuation: [[1, 0], [0, 1]]

safety:
  constraints:
    - name: disc
      h: (y1 - xo)**2 + (y2 - yo)**2 - ro**2
  desired: [kg*(xg - y1), kg*(yg - y2)]
  filter: {kind: half_sontag, tau: 0.0001}
  alpha: 1
  epsilon: 20
  sigma: 10

interface:
  reference: [r1, r2]
  feedforward: [r1_ff, r2_ff]
  control: [-K*(vx - r1) + r1_ff, -K*(vy - r2) + r2_ff]

start:
  point: [0, 0.2, 0.5, 0]
  goal: [xg, yg]
  horizon: 30        # s: kg = 0.25 needs about 14 s to arrive

units: {t: s, y1: m, y2: m, px: m, py: m, vx: m/s, vy: m/s}

certificate:
  route: lmi
  workspace: {y1: [-1, 5], y2: [-2.5, 2.5]}
  error_coordinates:
    - {name: e1, expr: vx - r1, bound: 2}
    - {name: e2, expr: vy - r2, bound: 2}
  mu: auto

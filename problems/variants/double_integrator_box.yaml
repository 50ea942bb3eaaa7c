# A start BOX for the double integrator: problems/double_integrator.yaml with its start
# point (0, 0.2, 0.5, 0) widened to the box X0 = [-0.1, 0.1] x [0.1, 0.3] x [0.4, 0.6] x
# [-0.1, 0.1] (px, py in m, vx, vy in m/s); everything else is unchanged.
#
# certify proves Theorem 2's start hypothesis for the whole box (condition start_in_W,
# label interval): pi(X0) = [-0.1, 0.1] x [0.1, 0.3] lies in Y; inf over X0 of
# h(pi(x)) >= 3.36956 (exactly 3.37, at the box point nearest the disc centre (2, 0):
# 1.9^2 + 0.1^2 - 0.5^2), sup over X0 of V(x) <= about 0.26 (V = e'Pe, e = v - kappa(p);
# dense sampling reaches 0.2517), beta = 4 and mu = 1.39999, so B + c >= about 3.18 on X0.
# Validation simulates the box's centre and its 16 corners besides the sampled starts, and
# the nominal run starts at the centre (which is the original start point).
#
# Planar double integrator tracking a planar single integrator.
#
# Where it comes from: the simplest instance of the paper's framework (Cohen et al.,
# "Safety-Critical Controller Synthesis with Reduced-Order Models", Sections III-IV).
# FOM: position p = (px, py) and velocity (vx, vy), acceleration input (ax, ay).
# ROM: the single integrator ydot = v with y = pi(x) = p and v = psi(x) = (vx, vy), so
# (dpi/dx) F = (vx, vy) = f + g psi exactly: d = 0, the ROM is exact.
# Interface: the velocity-tracking law u = -K (v - r) + r_ff, where r = kappa(pi(x)) is
# the safe ROM command and r_ff = J_kappa(y) (f + g psi) its derivative along the ideal
# ROM. With e = v - r the error obeys edot = -K e + (r_ff - rdot) = -K e - J_kappa d,
# and d = 0 here, so V = ||e||^2 decays at lambda = 2K with iota = 0.
# Safety: avoid a disc of radius 0.5 centred at (2, 0) on the way to the goal (4, 0.3)
# (start.goal: the nominal run from the start arrives there after about 8 s, inside Y).
# Filter: half_sontag with tau = 0.001. Its correction tau s a^T / (2 (R - N)) ~
# tau ||L_g h||^3 / (4 |N|) does not vanish far from the disc (it grows linearly with the
# distance from the disc centre): with tau = 0.1 it was 0.36 m/s at the goal, which put
# the filtered ROM's equilibrium near y1 = 6, outside Y (22 of 25 validation runs left Y).
# With tau = 0.001 it is 0.005 m/s at the goal: the equilibrium lies 1 cm from the goal and
# no validation run leaves Y. c = 0 either way (d = 0, iota = 0).
name: double_integrator_box
description: Planar double integrator, single-integrator ROM, one disc obstacle.

parameters:
  K: 4            # velocity-tracking gain of the interface, 1/s
  xo: 2           # obstacle centre (m)
  yo: 0
  ro: 0.5         # obstacle radius (m)
  xg: 4           # goal (m)
  yg: 0.3
  kg: 0.5         # desired-controller gain, 1/s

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
    - name: disc
      h: (y1 - xo)**2 + (y2 - yo)**2 - ro**2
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
  box: [[-0.1, 0.1], [0.1, 0.3], [0.4, 0.6], [-0.1, 0.1]]
  goal: [xg, yg]                # the point kappa_d steers to (m)

units: {t: s, y1: m, y2: m, px: m, py: m, vx: m/s, vy: m/s}

certificate:
  route: lmi
  workspace: {y1: [-1, 5], y2: [-2.5, 2.5]}
  error_coordinates:
    - {name: e1, expr: vx - r1, bound: 2}
    - {name: e2, expr: vy - r2, bound: 2}
  mu: auto

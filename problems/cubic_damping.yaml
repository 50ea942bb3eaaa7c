# Planar double integrator with a cubic-damping velocity tracker: the SOS route.
#
# Where it comes from: problems/double_integrator.yaml (the paper's framework, Sections
# III-IV) with the tracking law u = -K (v - r) - k3 (v - r)^3 + r_ff (componentwise cube):
# a weak linear gain K = 1/s and strong cubic damping k3 = 8 s/m^2. With e = v - r,
#   edot = -K e - k3 e^3 + (r_ff - rdot),   r_ff - rdot = -J_kappa d = 0 (d = 0 proved),
# a polynomial closed loop. V = ||e||^2 gives Vdot = -2K ||e||^2 - 2 k3 sum e_i^4
# <= -2K V everywhere, so decay rates up to 2K = 2 exist, with iota = 0 and c = 0.
# Why this problem needs the SOS route: the exact LMI route refuses the cubic, and the
# local route treats -k3 e^3 as an unknown sector-bounded perturbation, |phi| <= k3 b^2 |e|
# on |e_i| <= b = 1, i.e. L = 8 > K: no decay rate at all. The SOS conditions keep the
# sign of the cubic, so lambda up to 2 > alpha = 1.5 is certified.
# Goal and filter: the nominal run from the start reaches the goal (4, 0.3) (start.goal)
# after about 8 s, inside Y. half_sontag tau = 0.001: its correction tau ||L_g h||^3/(4|N|)
# does not vanish far from the disc (it grows linearly with the distance from the centre);
# with tau = 0.1 it held the filtered ROM's equilibrium near y1 = 6, outside Y, and the
# nominal run was still 0.9 m from the goal after 20 s. With tau = 0.001 the equilibrium is
# 6 mm from the goal. Start: vx = 1 m/s (was 0.5): with the sharper filter kappa(0, 0.2) =
# (1.23, 0.13), so from vx = 0.5 the tracking error is 0.74 m/s and V(x0) = 0.54 exceeds
# mu h(x0) = 0.38 (mu = 0.1): the start was outside W. From vx = 1, V(x0) = 0.07.
name: cubic_damping
description: Planar double integrator, cubic-damping velocity tracker, one disc obstacle (SOS route).

parameters:
  K: 1            # linear velocity-tracking gain of the interface, 1/s
  k3: 8           # cubic damping of the velocity error, s/m^2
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
  alpha: 1.5
  epsilon: 20
  # sigma omitted: d = 0 is proved (pi and psi read the state directly)

interface:
  reference: [r1, r2]          # r = kappa(pi(x))
  feedforward: [r1_ff, r2_ff]  # r_ff = J_kappa(y) (f(y) + g(y) psi(x))
  control: [-K*(vx - r1) - k3*(vx - r1)**3 + r1_ff, -K*(vy - r2) - k3*(vy - r2)**3 + r2_ff]

start:
  point: [0, 0.2, 1, 0]         # near the reduced-order surface: v0 ~ kappa(pi(x0))
  goal: [xg, yg]

units: {t: s, y1: m, y2: m, px: m, py: m, vx: m/s, vy: m/s}

certificate:
  route: sos
  workspace: {y1: [-1, 5], y2: [-2.5, 2.5]}
  error_coordinates:
    - {name: e1, expr: vx - r1, bound: 1}
    - {name: e2, expr: vy - r2, bound: 1}
  mu: auto
  sos: {degree: 2}

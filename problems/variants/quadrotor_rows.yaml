# The quadrotor of problems/quadrotor.yaml, redesigned for the local route with row-wise
# sector bounds: the closest this design family gets to a certificate. NOT CERTIFIED.
#   romsynth certify problems/variants/quadrotor_rows.yaml --out reports/quadrotor_rows
#   romsynth verify reports/quadrotor_rows/certificate.json problems/variants/quadrotor_rows.yaml
# (about 5 min: 54 row-wise entry bounds of the remainder, then the region candidates).
# Changes against quadrotor.yaml and why: kR = 10 (a fast attitude loop: the plain kR = 1
# cascade has -2 max Re eig A = 1 = alpha), vmax = 0.1 m/s, alpha = 0.25, epsilon = 100 and
# half_sontag tau = 0.001 (these keep ||J_kappa|| small: A1 = 0.231), the start moving at
# kappa(y0) so that V(x0) ~ 0, a domain of 1.5 cm/s-scale errors and 0.015 quaternion units.
# Measured: lambda = 0.906, gamma = 2.13, small-gain factor 0.501, the beta fixed point closes
# for cbar <= 0.014, but the inflation c = 0.313 at cbar = 0.0035 exceeds cbar (and r_o^2).
# c ~ epsilon gamma wbar^2 / (4 alpha (lambda - alpha)): lowering epsilon raises ||J_kappa||.
# The default test suite does not certify it (minutes of bounds): its exact fields are pinned
# in tests/data/exact_fields/quadrotor_rows.json and checked with python -m pytest -m slow.
name: quadrotor_rows
description: Quadrotor (paper Example 1/2), geometric velocity tracker, cylinder obstacle.

parameters:
  grav: 9.81      # m/s^2
  mass: 1         # kg
  kv: 2           # horizontal velocity gain, 1/s
  kz: 4           # altitude gain, 1/s^2
  kvz: 4          # vertical velocity gain, 1/s
  kR: 10          # attitude gain, 1/s (fast: see the header)
  kyaw: 2         # yaw-hold gain, 1/s
  z0: 1           # hover altitude, m
  xo: 2.5         # obstacle (cylinder) centre, m
  yo: 0
  ro: 0.5         # obstacle radius, m
  xg: 5           # goal, m
  yg: 0.1
  vmax: 0.1         # top speed of the desired controller, m/s
  dsat: 3         # distance over which kappa_d saturates, m (gain vmax/dsat = 1/s)

definitions:
  q: [qw, qx, qy, qz]
  R: quat_rotation(q)
  b3: R @ vector(0, 0, 1)
  a_des: vector(r1_ff - kv*(vx - r1), r2_ff - kv*(vy - r2), grav - kz*(pz - z0) - kvz*vz)
  b3d: a_des / norm(a_des)
  omega_cmd: kR * transpose(R) @ cross(b3, b3d) + vector(0, 0, -2*kyaw*(qw*qz + qx*qy))
  qdot: quat_product(q, vector(0, wx, wy, wz)) / 2
  accel: vector(0, 0, -grav) + b3 * tau / mass
  dist_goal: sqrt((xg - y1)**2 + (yg - y2)**2 + dsat**2)

fom:
  states: [px, py, pz, qw, qx, qy, qz, vx, vy, vz]
  inputs: [wx, wy, wz, tau]
  dynamics: vector(vx, vy, vz, qdot, accel)

rom:
  states: [y1, y2]
  inputs: [v1, v2]
  state_projection: [px, py]
  control_projection: [vx, vy]
  drift: [0, 0]
  actuation: [[1, 0], [0, 1]]

safety:
  constraints:
    - name: cylinder
      h: (y1 - xo)**2 + (y2 - yo)**2 - ro**2
  desired: [vmax*(xg - y1)/dist_goal, vmax*(yg - y2)/dist_goal]
  filter: {kind: half_sontag, tau: 0.001}
  alpha: 0.25
  epsilon: 100
  # sigma omitted, as in the paper: d = 0 is proved for this ROM

interface:
  reference: [r1, r2]
  feedforward: [r1_ff, r2_ff]
  control: vector(omega_cmd, mass*dot(a_des, b3))

start:
  point: [0, 0, 1, 1, 0, 0, 0, 0.0538701, 0.0017147, 0]

certificate:
  # The local route (docs/method.md, section 3): error coordinates z = (v - r, altitude
  # error, vertical velocity, vector part of the attitude error against the level hover
  # attitude), qw charted on the unit-quaternion manifold (qw > 0 on D), the remainder
  # sector-bounded on D x {|w_i| <= disturbance_bound}, w = (rdot, r_ff).
  route: local
  workspace: {y1: [-2, 9], y2: [-4, 4]}
  error_coordinates:
    - {name: ev1, expr: vx - r1, bound: 0.15}
    - {name: ev2, expr: vy - r2, bound: 0.15}
    - {name: ez, expr: pz - z0, bound: 0.1}
    - {name: evz, expr: vz, bound: 0.12}
    - {name: ax, expr: qx, bound: 0.015}
    - {name: ay, expr: qy, bound: 0.015}
    - {name: az, expr: qz, bound: 0.015}
  chart: {qw: sqrt(1 - qx**2 - qy**2 - qz**2)}
  disturbance_bound: 0.25
  local: {sector: rows}
  mu: auto

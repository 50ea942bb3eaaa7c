# Quadrotor with a geometric velocity tracker, planar single-integrator ROM.
#
# Where it comes from: the paper's Example 1 (FOM from CosnerICRA24) and Example 2
# (cylindrical obstacle, goal behind it, epsilon = 20, sigma omitted because
# grad h = L_g h and d = 0). The paper gives neither its gains nor its geometry: the
# numbers below are ours.
#
# Conventions:
# - state x = (p, q, pdot) with p = (px, py, pz) in m, the unit quaternion
#   q = (qw, qx, qy, qz) scalar first (Hamilton product), body-to-world, and the world
#   velocity pdot = (vx, vy, vz) in m/s; the world z axis points up.
# - input u = (omega, tau): body angular velocity (wx, wy, wz) in rad/s and the collective
#   thrust tau in N. Quaternion kinematics qdot = 1/2 q (x) (0, omega), so omega is
#   expressed in the body frame. Translational dynamics pddot = -g e_z + R(q) e_z tau / m.
# - ROM: y = pi(x) = (px, py), v = psi(x) = (vx, vy), ydot = v: (dpi/dx) F = (vx, vy)
#   exactly, so d = 0 (the paper says so).
# Interface (Lee, Leok and McClamroch style, velocity tracking instead of position):
# the desired acceleration a_des = (r_ff - kv (v_xy - r), -kz (pz - z0) - kvz vz) + g e_z,
# thrust tau = m a_des . b3 with the body z axis b3 = R e_z, and the body rates
# omega = kR R^T (b3 x b3d) toward b3d = a_des / ||a_des||, plus a yaw hold about b3.
# The loop is nonlinear (thrust direction, attitude), so the exact LMI route does not
# apply: a local or empirical certificate is needed.
# Gains and geometry were chosen (the paper gives neither) so that the paper's Fig. 2
# effect shows: with a 3 m/s command and a slow, underdamped attitude/velocity cascade
# (kv = 2/s, kR = 1/s), alpha = 2 lets the drone cut into the cylinder (measured
# min h = -0.158 m^2 at t = 2.7 s), while alpha = 1 (min h = 0.661) and alpha = 0.5
# (min h = 3.955) stay safe. With kR = 10/s no alpha up to 4 violated safety.
#   romsynth simulate problems/quadrotor.yaml --alpha 2,1,0.5 --horizon 12
# Local certificate (route local, below):
#   romsynth certify problems/quadrotor.yaml && romsynth verify reports/quadrotor/certificate.json problems/quadrotor.yaml
# NOT CERTIFIED, with these numbers: the cascade's linearisation at hover has
# max Re eig(A) = -1/2 (kv = 2, kR = 1: s^2 + s + 2), so -2 max Re eig(A) = 1 = alpha and
# the gain condition lambda > alpha cannot hold (verify confirms it exactly). A faster
# attitude loop does not rescue it: with kR = 10, vmax = 0.3 m/s, alpha = 0.5, the domain
# |v - r| <= 0.3, |pz - z0|, |vz| <= 0.2, |q_vec| <= 0.03 and |w_i| <= 0.5, the sound sector
# bound is L = 7.45 (sampled 7.36: the thrust-tilt coupling, 2 (a_des . b3) per unit of
# q_vec, varies with the thrust), while the sector LMI passes only up to L = 0.39 at
# lambda = 0.50 (19x too large). L shrinks about linearly with the domain, so a certificate
# of this form needs a domain and commands about 30x smaller (mm/s).
# Row-wise sector bounds (certificate.local: {sector: rows}, one S-procedure multiplier per
# row of phi) get further. With kR = 10, vmax = 0.1, alpha = 0.25, epsilon = 100,
# half_sontag tau = 0.001, the start moving at kappa(y0) = (0.0539, 0.0017) m/s, the domain
# |v - r| <= 0.15, |pz - z0| <= 0.1, |vz| <= 0.12, |q_vec| <= 0.015, |w_i| <= 0.25: the row-wise
# sector LMI passes (54 entries, largest 2.40), lambda = 0.906, gamma = 2.13, A1 = 0.231
# (sampled 0.229), the small-gain factor is 0.501 and the beta fixed point closes for
# cbar <= 0.014, but the inflation is c = 0.313 at cbar = 0.0035 (c must not exceed cbar, and
# 0.313 > r_o^2 = 0.25 would reach the obstacle's centre): c ~ epsilon gamma wbar^2 /
# (4 alpha (lambda - alpha)), and a smaller epsilon makes ||J_kappa|| and wbar grow (tau = 0.1:
# A1 = 0.60, small-gain factor 1.26; tau = 0.5: 2.65; q bounds 0.03: Omega_beta no longer fits,
# beta >= 0.12 against 0.018). No certified variant was found. The row-wise design is
# problems/variants/quadrotor_rows.yaml (NOT CERTIFIED; romsynth certify takes about 5 min,
# the 54 entry bounds; its exact numbers are in tests/data/exact_fields/quadrotor_rows.json).
# Goal (start.goal = (5, 0.1), for the report; the design is unchanged since it does not
# certify): simulated from the start, the run comes within the goal tolerance (0.27 m)
# after 8.4 s but does not stay: the half-Sontag correction with tau = 0.1, which does not
# vanish far from the cylinder, pushes the filtered ROM's equilibrium past the goal (the run
# is at (5.9, 0.1), 0.93 m beyond it, after 20 s; pi(x) stays inside Y).
name: quadrotor
description: Quadrotor (paper Example 1/2), geometric velocity tracker, cylinder obstacle.

parameters:
  grav: 9.81      # m/s^2
  mass: 1         # kg
  kv: 2           # horizontal velocity gain, 1/s
  kz: 4           # altitude gain, 1/s^2
  kvz: 4          # vertical velocity gain, 1/s
  kR: 1           # attitude gain, 1/s (a slow attitude loop: see the alpha sweep)
  kyaw: 2         # yaw-hold gain, 1/s
  z0: 1           # hover altitude, m
  xo: 2.5         # obstacle (cylinder) centre, m
  yo: 0
  ro: 0.5         # obstacle radius, m
  xg: 5           # goal, m
  yg: 0.1
  vmax: 3         # top speed of the desired controller, m/s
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
  filter: {kind: half_sontag, tau: 0.1}
  alpha: 1
  epsilon: 20
  # sigma omitted, as in the paper: d = 0 is proved for this ROM

interface:
  reference: [r1, r2]
  feedforward: [r1_ff, r2_ff]
  control: vector(omega_cmd, mass*dot(a_des, b3))

start:
  point: [0, 0, 1, 1, 0, 0, 0, 0, 0, 0]
  goal: [xg, yg]

units: {t: s, y1: m, y2: m, px: m, py: m, pz: m, vx: m/s, vy: m/s, vz: m/s}

certificate:
  # The local route (docs/method.md, section 3): error coordinates z = (v - r, altitude
  # error, vertical velocity, vector part of the attitude error against the level hover
  # attitude), qw charted on the unit-quaternion manifold (qw > 0 on D), the remainder
  # sector-bounded on D x {|w_i| <= disturbance_bound}, w = (rdot, r_ff).
  route: local
  workspace: {y1: [-2, 9], y2: [-4, 4]}
  error_coordinates:
    - {name: ev1, expr: vx - r1, bound: 1}
    - {name: ev2, expr: vy - r2, bound: 1}
    - {name: ez, expr: pz - z0, bound: 0.5}
    - {name: evz, expr: vz, bound: 0.5}
    - {name: ax, expr: qx, bound: 0.25}
    - {name: ay, expr: qy, bound: 0.25}
    - {name: az, expr: qz, bound: 0.25}
  chart: {qw: sqrt(1 - qx**2 - qy**2 - qz**2)}
  disturbance_bound: 6
  mu: auto

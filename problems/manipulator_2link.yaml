# Planar two-link arm with a computed-torque interface, joint-space single-integrator ROM.
#
# Where it comes from: the fully actuated robots of TamasRAL22 (model-free safety-critical
# control for robotic systems), as cited by the paper; the arm is the standard planar
# two-link manipulator with point masses at the link ends (Spong, Hutchinson and
# Vidyasagar, "Robot Modeling and Control", Sec. 7.4 with point masses).
# FOM: joint angles q = (q1, q2) in rad, rates (dq1, dq2), torques (t1, t2) in N m:
#   M(q) qdd + c(q, dq) + G(q) = t.
# ROM: y = q, v = dq, ydot = v: d = 0 exactly (joint-space single integrator).
# Interface: computed torque t = M(q) (r_ff - K (dq - r)) + c(q, dq) + G(q), which
# feedback-linearizes the arm: the closed loop is qdd = r_ff - K (dq - r) exactly, so
# with e = dq - r the error dynamics are edot = -K e + (r_ff - rdot), linear.
# Safety: keep the joint configuration out of a disc in joint space around (0.8, 0.6) rad
# (a configuration where the arm would hit a fixture), on the way from rest at q = (0, 0)
# to the goal (1.6, 1.4) rad (start.goal; reached after about 8 s, inside Y).
# Why this goal: the former goal (1.6, 1.2) lay on the ray from the start through the disc
# centre, so in front of the disc kappa_d was anti-parallel to grad h and the nominal run
# stopped at a deadlock near (0.51, 0.38), 1.36 rad from the goal. With (1.6, 1.4) the ray
# passes 0.075 rad from the centre and the filter steers round the disc.
# Filter: half_sontag tau = 0.001. Its correction tau ||L_g h||^3/(4|N|) does not vanish
# far from the disc (it grows linearly with the distance from the centre): with tau = 0.1
# and this goal the nominal run passed the goal and was at (2.33, 2.14) after 20 s, 1.0 rad
# beyond it; with tau = 0.001 the filtered ROM's equilibrium is 6 mrad from the goal.
name: manipulator_2link
description: Planar two-link arm, computed-torque interface, joint-space single integrator.

parameters:
  m1: 1        # kg
  m2: 1        # kg
  l1: 1        # m
  l2: 1        # m
  grav: 9.81   # m/s^2
  K: 5         # joint-rate tracking gain, 1/s
  qo1: 0.8     # centre of the forbidden joint-space disc, rad
  qo2: 0.6
  ro: 0.3      # its radius, rad
  qg1: 1.6     # goal configuration, rad
  qg2: 1.4
  kg: 0.5      # desired-controller gain, 1/s

definitions:
  M: [[(m1 + m2)*l1**2 + m2*l2**2 + 2*m2*l1*l2*cos(q2), m2*l2**2 + m2*l1*l2*cos(q2)],
      [m2*l2**2 + m2*l1*l2*cos(q2), m2*l2**2]]
  hc: m2*l1*l2*sin(q2)
  cvec: [-hc*(2*dq1*dq2 + dq2**2), hc*dq1**2]
  G: [(m1 + m2)*grav*l1*cos(q1) + m2*grav*l2*cos(q1 + q2), m2*grav*l2*cos(q1 + q2)]
  torque: vector(t1, t2)
  qdd: inv(M) @ (torque - cvec - G)
  aref: vector(r1_ff - K*(dq1 - r1), r2_ff - K*(dq2 - r2))

fom:
  states: [q1, q2, dq1, dq2]
  inputs: [t1, t2]
  dynamics: vector(dq1, dq2, qdd)

rom:
  states: [y1, y2]
  inputs: [v1, v2]
  state_projection: [q1, q2]
  control_projection: [dq1, dq2]
  drift: [0, 0]
  actuation: [[1, 0], [0, 1]]

safety:
  constraints:
    - name: fixture
      h: (y1 - qo1)**2 + (y2 - qo2)**2 - ro**2
  desired: [kg*(qg1 - y1), kg*(qg2 - y2)]
  filter: {kind: half_sontag, tau: 0.001}
  alpha: 1
  epsilon: 20
  # sigma omitted: d = 0 is proved (joint-space single integrator)

interface:
  reference: [r1, r2]
  feedforward: [r1_ff, r2_ff]
  control: M @ aref + cvec + G

start:
  point: [0, 0, 0, 0]
  goal: [qg1, qg2]

units: {t: s, y1: rad, y2: rad, q1: rad, q2: rad, dq1: rad/s, dq2: rad/s}

certificate:
  route: lmi
  workspace: {y1: [-1, 2.5], y2: [-1, 2.5]}
  error_coordinates:
    - {name: e1, expr: dq1 - r1, bound: 2}
    - {name: e2, expr: dq2 - r2, bound: 2}
  mu: auto

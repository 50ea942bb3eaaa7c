# A linearized ARCHER-like hopper: a SURROGATE for the paper's hardware section.
#
# Where it comes from: the paper's Section V (ARCHER, a 3D hopping robot, with the ROM
# y = (x, y), v = (xdot, ydot), a single integrator, alpha = 0.4, several obstacles combined
# into one barrier, kappa_d driving the robot from one place to another). ARCHER itself is
# hybrid (flight and stance phases) and its interface is a learned zero-dynamics policy;
# neither can be written as a smooth vector field. This file replaces it by a smooth,
# linearized surrogate of its horizontal dynamics about upright hopping: the horizontal
# velocity is driven by the body tilt (gravity times tilt angle, as for an inverted
# pendulum on average over a hop), the tilt by the tilt rates, and the rates by the
# flywheel torques. It is NOT ARCHER: conclusions carry over only as far as the surrogate
# does.
# FOM: x = (px, py, vx, vy, thx, thy, wx, wy): position (m), velocity (m/s), roll and
# pitch tilt (rad), their rates (rad/s); inputs (tx, ty): torques divided by the inertia
# (rad/s^2):  vx' = grav thy,  vy' = -grav thx,  thx' = wx, thy' = wy, wx' = tx, wy' = ty.
# ROM: y = (px, py), v = (vx, vy), ydot = v: d = 0 exactly (so sigma is omitted).
# Interface: a linear cascaded velocity tracker per axis,
#   ty = -k1 (vx - r1) - k2 thy - k3 wy,   tx = k1 (vy - r2) - k2 thx - k3 wx,
# with characteristic polynomial s^3 + k3 s^2 + k2 s + grav k1 per axis. The error
# coordinates z = (vx - r1, thy, wy, vy - r2, thx, wx) obey zdot = A z + E rdot exactly.
# The position loop has relative degree three, so a feed-forward of r_ff alone cannot
# cancel rdot: none is used, and w = rdot.
#
# ---- Design (each number and why) ------------------------------------------------------
# Scene: a corridor Y = [-0.5, 8.5] x [-1.5, 1.5] m between three boulders, discs of
#   radius r_o = 1.8 m centred OUTSIDE Y at (2, 1.9), (4.6, -1.9), (7.2, 1.9): their rims
#   reach y2 = +0.1, -0.1, +0.1, so the straight line from the start (0, 0) to the goal
#   (8, 0) (start.goal) grazes each rim at 0.1 m and the filter has to steer a slalom
#   (nominal FOM run, 60 s: min h = 0.125 m; within the goal tolerance 0.19 m after 53.5 s,
#   0.07 m from the goal at 60 s, pi(x) inside Y throughout: start.horizon = 60).
#   Why large discs with centres outside Y: the curvature 1/r_o is small, which keeps
#   ||J_kappa|| (the small-gain quantity) small; and the centres, where the distance form
#   is not differentiable and no input meets the ISSf condition, are not in Y at all, so
#   Y_c never meets them (the sampled region cap is cbar = 1.394).
# Barriers: distance form h_i = ||y - o_i|| - r_o (metres). ||grad h_i|| = 1, so the ISSf
#   term (1/eps)||L_g h||^2 <= 1/eps everywhere and c is a penetration depth in metres.
#   The paper's quadratic form makes that term 4 d^2/eps, larger than alpha h far away
#   unless eps > 4/alpha, and its exponentials exp(-k h_i) enclose badly far away.
# Composition: log-sum-exp with sharpness k = 3: undercut log(3)/3 = 0.366 m < r_o = 1.8 m.
#   The composition's three saddles (romsynth inspect) all lie in the safe set with b < 0:
#   (3.30, 0.00) h = 0.27, (5.90, 0.00) h = 0.27, (4.60, 0.99) h = 0.63 (b = -alpha h =
#   -0.108, -0.108, -0.251), so kappa = kappa_d there. A small k keeps the ridge curvature
#   (~ k) small and the weights exp(-k h_i)/sum_l exp(-k h_l) well enclosed on boxes.
# Filter: half_sontag, tau = 0.01 (m/s)^2: phi(0) = sqrt(tau)/2 = 0.05 m/s. Its division-
#   free form stays finite at the saddles (a = 0, N < 0), so J_kappa has a sound bound
#   there; softplus and gaussian have no elementary form at a = 0 and cannot be bounded
#   on a box that contains a saddle of the composition (softplus: measured non-finite).
# alpha = 0.4 (the paper's value). epsilon = 40: b < 0 from the ISSf term wherever
#   h > 1/(alpha eps) = 0.0625 m, so the filter acts only near the rims, and J_kappa stays
#   small. Measured with this scene and loop: eps = 10 does not close (closest miss
#   c = 0.24 > cbar = 0.044), eps = 20 gives c = 0.034, eps = 40 gives c = 0.021
#   (c ~ eps gamma wbar^2 / (4 alpha (lambda - alpha)), but the sound bounds behind wbar
#   fall as the filter gets gentler).
# kappa_d: vmax (g - y)/sqrt(||g - y||^2 + dsat^2) toward the goal g = (8, 0), vmax =
#   0.16 m/s (a slow command: wbar and c grow like vmax^2), dsat = 0.5 m (smooth
#   saturation; sup ||J_kappa_d|| = vmax/dsat = 0.32 1/s). Why 0.16 and not the former
#   0.1: at 0.1 m/s the 8 m slalom takes about 80 s (the nominal run was at y1 = 5.7 after
#   60 s); at 0.16 m/s it arrives in 53.5 s. c rose from 0.0015 to 0.0044 (below).
# Interface gains: distinct real poles -8, -12, -16 rad/s per axis: k3 = 36, k2 = 416,
#   grav k1 = 1536 (-2 max Re eig A = 16). Distinct poles keep the decay LMI well
#   conditioned (40 of 48 sweep answers pass the exact check; the old triple pole at -8
#   failed above lambda ~ 11); the slowest pole, 8 rad/s, is the velocity loop.
#   Poles -6, -10, -14 gave c = 0.129 after the seven region candidates (eps = 20, goal
#   at (8.5, 0)).
# Error-coordinate bounds (the domain D of the linearization): |v - r| <= 1 m/s,
#   |tilt| <= 0.3 rad (17 deg, small-angle model), |rate| <= 3 rad/s; Omega_beta uses
#   4.4 % of the tightest one.
# Start: on the reduced-order surface, v0 = kappa(0, 0) = (0.15252, -0.00680) to five
#   digits, upright and without rates: V(x0) <= 6.1e-10. Starting at rest (tracking error
#   0.094 m/s with vmax = 0.1) forces beta >= V(x0) ~ 0.19 and c ~ 0.6 > cbar (measured on
#   a similar corridor): the proof then does not close.
#
# ---- Measured: romsynth certify problems/hopper_linear.yaml -------------------------------
# Now, vmax = 0.16 (3 min 45 s alone, 9 min 17 s beside another certify on 2 CPUs; romsynth
# verify: VERIFIED): CERTIFIED, c = 0.0044 m (0.00437 and 0.00438 in two runs; cbar =
# 0.0047 to 0.0050), lambda = 5.543, gamma = 0.4230, mu = 0.5143, beta = 1.76e-4 >
# iota/lambda = 1.62e-4 (small-gain factor 0.142), sound bounds A1 = 0.514 (sampled
# 0.471), A0 = 0.0393 (sampled 0.0284), wbar = 0.0461; validation 25 runs + 40
# falsifier runs, no violation, none leaves Y (worst h + c = 0.029). The same code with
# vmax = 0.1 gives c = 0.00153 (cbar = 0.00164, A1 = 0.400, A0 = 0.0241), no run leaving Y.
# Earlier record, vmax = 0.1, with an older bounder (one run, 2 CPUs):
# CERTIFIED: h(pi(x(t))) >= -c = -0.0206 m while pi(x) stays in Y (a 2 cm penetration
# bound on 1.8 m discs). lambda = 5.543, gamma = 0.4230, rho = 1, mu = mu_max = 0.5143
# (gain condition tight), beta = 8.24e-4 > iota/lambda = 7.64e-4, small-gain factor
# sqrt(gamma/lambda) sup||J_kappa g|| = 0.213, sound bounds over Y_cbar (cbar = 0.0232):
# sup||J_kappa g|| = 0.772 (sampled 0.374), sup||J_kappa kappa|| = 0.0779 (sampled 0.0244),
# ISSf separation 0.0495 > 0; region candidates cbar = 1.394 (open), 0.697, 0.400, 0.126,
# 0.0385, 0.0232 (all close); validation 25 runs + 40 falsifier runs, no violation (worst
# h + c = 0.045). Run time 5 min 25 s to 5 min 40 s (six bound rounds of about 50 s, each
# three 3000-box searches; then validation, code emission and report). romsynth verify of
# the certificate: VERIFIED in 1 min 42 s (its re-bounds, with twice the boxes, give
# sup||J_kappa g|| <= 0.440 and sup||J_kappa kappa|| <= 0.0321).
# Designs tried before this one (all with the same FOM and ROM):
#   the shipped file (quadratic h, k = 20, softplus, eps = 5, triple pole -8): the ISSf
#   term acts everywhere, sup ||J_kappa g|| ~ 18, small-gain factor 8.4; three discs of
#   r = 0.4-0.6 m inside Y with the distance form (k = 3..20, softplus or half_sontag,
#   eps = 5..40): sampled c ~ 0.01, but the sound bounds of J_kappa were non-finite
#   while certify bounded only the plain form of kappa (the log-sum-exp weights, and
#   softplus at the saddles), and with the filter's identical forms still loose
#   (sup ||J_kappa g|| <= 2.1 against a sampled 0.39), so the region never closed;
#   a corridor with rims crossing the centre line (+-0.2 m, Y 10.5 m long): sound
#   sup ||J_kappa g|| = 2.39 (sampled 0.64), no candidate closes.
name: hopper_linear
description: Linearized hopper surrogate of ARCHER (paper Sec. V), a corridor between three boulders, alpha = 0.4.

parameters:
  grav: 9.81
  p1: 8                # closed-loop poles of each axis, 1/s (distinct, real)
  p2: 12
  p3: 16
  k1: p1*p2*p3/grav
  k2: p1*p2 + p1*p3 + p2*p3
  k3: p1 + p2 + p3
  ro: 1.8              # boulder radius, m
  ox1: 2               # boulder centres, m (all outside the workspace)
  oy1: 1.9
  ox2: 4.6
  oy2: -1.9
  ox3: 7.2
  oy3: 1.9
  xg: 8                # goal, m
  yg: 0
  vmax: 0.16           # top commanded speed, m/s (0.1 needed ~80 s for the 8 m)
  dsat: 0.5            # saturation distance of kappa_d, m

definitions:
  dist_goal: sqrt((xg - y1)**2 + (yg - y2)**2 + dsat**2)

fom:
  states: [px, py, vx, vy, thx, thy, wx, wy]
  inputs: [tx, ty]
  dynamics: [vx, vy, grav*thy, -grav*thx, wx, wy, tx, ty]

rom:
  states: [y1, y2]
  inputs: [v1, v2]
  state_projection: [px, py]
  control_projection: [vx, vy]
  drift: [0, 0]
  actuation: [[1, 0], [0, 1]]

safety:
  constraints:
    - {name: boulder1, h: sqrt((y1 - ox1)**2 + (y2 - oy1)**2) - ro}
    - {name: boulder2, h: sqrt((y1 - ox2)**2 + (y2 - oy2)**2) - ro}
    - {name: boulder3, h: sqrt((y1 - ox3)**2 + (y2 - oy3)**2) - ro}
  combine: {method: log_sum_exp, sharpness: 3}
  desired: [vmax*(xg - y1)/dist_goal, vmax*(yg - y2)/dist_goal]
  filter: {kind: half_sontag, tau: 0.01}
  alpha: 0.4
  epsilon: 40
  # sigma omitted: d = 0 is proved for this ROM

interface:
  reference: [r1, r2]
  control: [k1*(vy - r2) - k2*thx - k3*wx, -k1*(vx - r1) - k2*thy - k3*wy]

start:
  point: [0, 0, 0.15252, -0.0068, 0, 0, 0, 0]   # on the reduced-order surface: v0 = kappa(0, 0)
  goal: [xg, yg]
  horizon: 60          # s: the 8 m slalom at 0.16 m/s arrives after 53.5 s

units: {t: s, y1: m, y2: m, px: m, py: m, vx: m/s, vy: m/s, thx: rad, thy: rad, wx: rad/s, wy: rad/s}

certificate:
  route: lmi
  workspace: {y1: [-0.5, 8.5], y2: [-1.5, 1.5]}
  error_coordinates:
    - {name: ex, expr: vx - r1, bound: 1}
    - {name: ey, expr: vy - r2, bound: 1}
    - {name: thy_e, expr: thy, bound: 0.3}
    - {name: thx_e, expr: thx, bound: 0.3}
    - {name: wy_e, expr: wy, bound: 3}
    - {name: wx_e, expr: wx, bound: 3}
  mu: auto

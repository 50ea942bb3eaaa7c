# A scalar velocity loop with a cubic remainder: e = v - r obeys edot = -K e + e^3 - (rdot - r_ff).
# On |e| <= b the sector bound is |e^3| <= b^2 |e|, so V = e^2 decays at the analytic local
# rate 2 (K - b^2) = 3.5 (K = 2, b = 0.5). Used by tests/routes/test_local_route.py.
name: cubic_loop
parameters: {K: 2}
fom:
  states: [p, v]
  inputs: [u]
  dynamics: [v, u]
rom:
  states: [y]
  inputs: [w]
  state_projection: [p]
  control_projection: [v]
  drift: [0]
  actuation: [[1]]
safety:
  constraints:
    - {name: wall, h: y + 1}
  desired: [-0.2 - 0.1*y]
  filter: {kind: softplus, tau: 0.05}
  alpha: 0.5
  epsilon: 20
interface:
  reference: [r]
  feedforward: [r_ff]
  control: [-K*(v - r) + (v - r)**3 + r_ff]
start:
  point: [1, 0.1]
certificate:
  route: local
  workspace: {y: [-2, 3]}
  error_coordinates:
    - {name: e, expr: v - r, bound: 0.5}

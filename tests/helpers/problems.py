"""The canonical small problems the tests share: one place per problem (issue 19, item 4).

Each name below is a problem the tests of two or more files use: a problem text (YAML, as a
problem file holds it), the path of a problem file, or a function that returns the text of a
shipped problem edited the same way each time. Its docstring (or comment) says what the
problem is for. A text that one test file alone uses stays in that file.

Edits are plain text replacements of whole lines or fields, and each checks that what it
replaces is there, so a change to a shipped problem fails loudly here instead of quietly
testing the unedited problem.
"""

from __future__ import annotations

import re

from helpers import DATA, PROBLEMS

# ----------------------------------------------------------------- edits of a problem text


def edited(text: str, *replacements: tuple[str, str]) -> str:
    """``text`` with each ``(old, new)`` replaced in turn; every ``old`` must occur."""
    for old, new in replacements:
        assert old in text, f"{old!r} not in the problem"
        text = text.replace(old, new)
    return text


CONTROL_LINE = re.compile(r"^  control: .*$", re.MULTILINE)


def with_interface(text: str, line: str) -> str:
    """``text`` with its one ``interface.control`` line replaced by ``line`` (verbatim)."""
    assert len(CONTROL_LINE.findall(text)) == 1, "expected one interface.control line"
    return CONTROL_LINE.sub(lambda _match: line, text)


def empirical(text: str) -> str:
    """A problem certified on the lmi route, moved to the empirical route (evidence only)."""
    return edited(text, ("  route: lmi", "  route: empirical"))


# ----------------------------------------------------------------- the minimal problem
MINIMAL = """\
name: minimal
parameters:
  K: 4
fom:
  states: [px, py, vx, vy]
  inputs: [ax, ay]
  dynamics: [vx, vy, ax, ay]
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
      h: (y1 - 2)**2 + y2**2 - 0.25
  desired: [0.5*(4 - y1), -0.5*y2]
  filter: {kind: half_sontag, tau: 0.1}
  alpha: 1
  epsilon: 2
  sigma: 1
interface:
  reference: [r1, r2]
  feedforward: [r1_ff, r2_ff]
  control: [-K*(vx - r1) + r1_ff, -K*(vy - r2) + r2_ff]
start:
  point: [0, 0.2, 0.5, 0]
certificate:
  route: lmi
  workspace: {y1: [-1, 5], y2: [-2.5, 2.5]}
  mu: auto
"""
"""A minimal valid problem: a point mass (4 states) steered around one disc, on the lmi
route. The base of the loader's tests: every hostile or malformed input is a small edit of it."""

MINIMAL_H_LINE = "      h: (y1 - 2)**2 + y2**2 - 0.25"
"""MINIMAL's one constraint line (the disc of radius 1/2 at (2, 0))."""


def minimal_with_h(h: str) -> str:
    """MINIMAL with its constraint function replaced by ``h`` (an expression as text)."""
    return edited(MINIMAL, (MINIMAL_H_LINE, f"      h: {h}"))


# ----------------------------------------------------------------- the planar row-wise loop
PLANAR_ROWS = """\
name: planar_rows
parameters: {K: 2, c: 1, a: 1}
fom:
  states: [px, py, vx, vy]
  inputs: [ux, uy]
  dynamics: [vx, vy, ux, uy]
rom:
  states: [y1, y2]
  inputs: [w1, w2]
  state_projection: [px, py]
  control_projection: [vx, vy]
  drift: [0, 0]
  actuation: [[1, 0], [0, 1]]
safety:
  constraints:
    - {name: wall, h: y1 + 1}
  desired: [-0.2 - 0.1*y1, -0.1*y2]
  filter: {kind: softplus, tau: 0.05}
  alpha: 0.5
  epsilon: 20
interface:
  reference: [r1, r2]
  feedforward: [r1_ff, r2_ff]
  control:
    - -K*(vx - r1) - c*(vx - r1)**3 + a*(vy - r2)**2 + r1_ff
    - -K*(vy - r2) - c*(vy - r2)**3 + r2_ff
start:
  point: [1, 0, -0.3, 0]
certificate:
  route: local
  workspace: {y1: [-2, 3], y2: [-2, 2]}
  local: {sector: rows}
  error_coordinates:
    - {name: e1, expr: vx - r1, bound: 0.5}
    - {name: e2, expr: vy - r2, bound: 0.5}
"""
"""A planar loop on the local route with the row-wise sector bound (local: {sector: rows}).

Its error dynamics are e' = -K e + phi(e), phi_1 = -c e1^3 + a e2^2, phi_2 = -c e2^3 on
|e1|, |e2| <= 1/2, so every entry of the row-wise bound is known analytically (see
tests/routes/test_local_rows.py); the one certificate of the local_rows route the tests read."""

# ----------------------------------------------------------------- the double integrator

DOUBLE_INTEGRATOR = PROBLEMS / "double_integrator.yaml"
"""The shipped double integrator: a point mass tracking a velocity ROM around one disc,
certified exactly on the lmi route. The reference problem of most end-to-end tests."""

DI_START = "point: [0, 0.2, 0.5, 0]"
"""The double integrator's start (px, py, vx, vy), as its file writes it."""

DI_START_OUTSIDE_W = "point: [1.8, 0, 0, 0]"
"""A start inside the disc (px = 1.8, 0.2 from its centre): h(pi(x0)) < 0, outside W."""

DI_FILTER = "filter: {kind: half_sontag, tau: 0.001}"
"""The double integrator's safety filter, as its file writes it."""


def double_integrator_text() -> str:
    """The text of the shipped double integrator (the base of its edited variants)."""
    return DOUBLE_INTEGRATOR.read_text()


def double_integrator_start_outside_w() -> str:
    """The double integrator started inside the obstacle: must not certify (start_in_W)."""
    return edited(double_integrator_text(), (DI_START, DI_START_OUTSIDE_W))


def double_integrator_with_filter(spec: str) -> str:
    """The double integrator with its filter replaced by ``spec`` (e.g. ``{kind: qp}``)."""
    return edited(double_integrator_text(), (DI_FILTER, f"filter: {spec}"))


def double_integrator_empirical() -> str:
    """The double integrator on the empirical route: its decay rate estimated by sampling."""
    return empirical(double_integrator_text())


def double_integrator_black_box(description: str = "box", route: str = "lmi") -> str:
    """The double integrator whose interface is a black box (no formula for u), described
    as ``description`` (a YAML flow scalar, written verbatim); ``route: empirical`` moves
    it to the empirical route first, the only route a black box can be certified on."""
    text = double_integrator_text()
    if route == "empirical":
        text = empirical(text)
    else:
        assert route == "lmi", route
    return with_interface(text, "  black_box: {description: " + description + "}")


def synthesized(name: str, synthesize: str) -> str:
    """Shipped problem ``name`` with its hand-written interface law replaced by a
    ``synthesize:`` block (``synthesize`` is its YAML flow mapping, e.g. ``{method: lqr}``)."""
    return with_interface((PROBLEMS / f"{name}.yaml").read_text(), f"  synthesize: {synthesize}")


# ----------------------------------------------------------------- the cubic scalar loop

CUBIC_LOOP = DATA / "cubic_loop.yaml"
"""A scalar loop with a cubic error term, e' = -K e + e^3 on |e| <= 1/2, on the local
route: certified with the analytic sector b^2 = 1/4, the local route's reference problem."""


def cubic_loop_lmi() -> str:
    """The cubic loop moved to the exact lmi route, which must refuse it (not certified:
    its error dynamics are not linear, the term ``**3`` named)."""
    return edited(CUBIC_LOOP.read_text(), ("route: local", "route: lmi"))

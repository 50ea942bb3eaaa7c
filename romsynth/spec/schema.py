"""The problem file's structure, as pydantic models (also exported as JSON Schema).

These models check the *shape* of the file: which keys exist, which are required, what
is a list and what is a scalar. Every scalar arrives as text (see
:mod:`romsynth.spec.yamlsafe`); expressions are parsed later, by
:mod:`romsynth.spec.build`, into sympy objects. Unknown keys are errors
(``extra="forbid"``). Field names follow the paper: ``state_projection`` is pi,
``control_projection`` is psi, ``drift`` is f, ``actuation`` is g.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, WithJsonSchema

__all__ = [
    "ProblemFile",
    "FomSection",
    "RomSection",
    "SafetySection",
    "ConstraintEntry",
    "CombineSection",
    "FilterSection",
    "InterfaceSection",
    "BlackBoxSection",
    "SynthesizeSection",
    "StartSection",
    "CertificateSection",
    "ErrorCoordinateEntry",
    "LmiOptions",
    "LocalOptions",
    "SosOptions",
    "EmpiricalOptions",
    "FILTER_KINDS",
    "ROUTES",
    "PLANNED_ROUTES",
]

_EXPR_SCHEMA = {
    "anyOf": [{"type": "number"}, {"type": "string"}],
    "description": "An expression of romsynth's expression language (see docs/problem-format.md)",
}
Expr = Annotated[str, WithJsonSchema(_EXPR_SCHEMA)]
"""An expression: a number or a string in romsynth's expression language."""

Name = Annotated[str, WithJsonSchema({"type": "string", "pattern": "^[A-Za-z][A-Za-z0-9_]*$"})]
Vector = list[Expr] | Expr
"""A vector: a list of scalar expressions, or one expression whose value is a vector."""
MatrixRows = list[list[Expr]] | Expr
"""A matrix: a list of rows (each a list of expressions), or one matrix-valued expression."""
Interval = Annotated[list[Expr], Field(min_length=2, max_length=2)]
UnitText = Annotated[str, Field(pattern=r"^[A-Za-z0-9/^*. ()%-]{1,16}$")]

FILTER_KINDS = ("qp", "softplus", "gaussian", "sontag", "half_sontag")
ROUTES = ("lmi", "local", "sos", "empirical")
"""The implemented certificate routes (``romsynth.routes.catalog.ROUTES`` has the same names)."""

PLANNED_ROUTES = {
    "given": "a simulation function V declared in the problem file",
}
"""Routes of the paper not implemented yet: refused on loading, naming what they would be."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, str_strip_whitespace=True)


class FomSection(_Strict):
    """The full-order model xdot = F(x, u) (the paper's eq. full-order-dyn)."""

    states: list[Name] = Field(min_length=1, description="names of the FOM state x")
    inputs: list[Name] = Field(min_length=1, description="names of the FOM input u")
    dynamics: Vector = Field(description="F(x, u), one expression per state")


class RomSection(_Strict):
    """The idealized reduced-order model ydot = f(y) + g(y) v with y = pi(x), v = psi(x)."""

    states: list[Name] = Field(min_length=1, description="names of the ROM state y")
    inputs: list[Name] = Field(min_length=1, description="names of the ROM input v")
    state_projection: Vector = Field(description="pi(x): y = pi(x), in the FOM state only")
    control_projection: Vector = Field(description="psi(x): v = psi(x), in the FOM state only")
    drift: Vector = Field(description="f(y), the ROM drift")
    actuation: MatrixRows = Field(description="g(y), the ROM actuation matrix (n x m)")


class ConstraintEntry(_Strict):
    """One safety constraint h_i(y) >= 0 (the paper's eq. C)."""

    name: Name
    h: Expr = Field(description="h_i(y), smooth, in the ROM state only")


class CombineSection(_Strict):
    """How several constraints become one barrier h."""

    method: Literal["log_sum_exp"] = "log_sum_exp"
    sharpness: Expr = Field(description="k in h = -(1/k) log(sum_i exp(-k h_i))")


class FilterSection(_Strict):
    """The ROM safety filter kappa built from kappa_d (docs/method.md, section 2)."""

    kind: Literal["qp", "softplus", "gaussian", "sontag", "half_sontag"]
    tau: Expr | None = Field(
        default=None, description="smoothing parameter of a smooth filter (not the ISSf gain)"
    )


class SafetySection(_Strict):
    """Safety constraint(s), the desired ROM controller and the ISSf gains (eq. issf-rom)."""

    constraints: list[ConstraintEntry] = Field(min_length=1)
    combine: CombineSection | None = None
    desired: Vector = Field(description="kappa_d(y), the desired ROM input, in y only")
    filter: FilterSection
    alpha: Expr = Field(description="alpha > 0 in eq. issf-rom")
    epsilon: Expr = Field(description="epsilon > 0 in eq. issf-rom")
    sigma: Expr | None = Field(
        default=None,
        description="sigma > 0 in eq. issf-rom; omit to drop the term (only when d = 0 is proved)",
    )


class BlackBoxSection(_Strict):
    """A black-box interface: code named on the command line, never in the file."""

    description: str = ""


class SynthesizeSection(_Strict):
    """Build the interface (and its simulation function) instead of declaring it.

    ``feedback_linearization``: u = (L_G psi)^+ (-L_F psi + r_ff - K (psi - r)) for a
    control-affine FOM whose psi has relative degree one; ``gain`` is K (a scalar or an
    m x m matrix). ``lqr``: LQR on the error dynamics with ``state_weight`` (p x p) and
    ``input_weight`` (M x M). ``lmi``: the joint state-feedback LMI in Q = P^-1, Y = K Q
    with the effort bound ``max_effort`` (||u_fb|| <= max_effort on {V <= 1}) and either
    the largest decay rate (``decay`` omitted) or the smallest gamma at ``decay``.
    """

    method: Literal["lmi", "lqr", "feedback_linearization"]
    gain: Expr | list[list[Expr]] | None = None
    state_weight: list[list[Expr]] | Expr | None = None
    input_weight: list[list[Expr]] | Expr | None = None
    max_effort: Expr | None = None
    decay: Expr | None = None


class InterfaceSection(_Strict):
    """The interface u = k(x, r, r_ff): the FOM's tracking controller (Definition 1)."""

    reference: list[Name] = Field(
        min_length=1, description="names of the components of r = kappa(pi(x))"
    )
    feedforward: list[Name] | None = Field(
        default=None,
        description="names of the components of r_ff = J_kappa(y) (f(y) + g(y) psi(x))",
    )
    control: Vector | None = Field(
        default=None, description="k(x, r, r_ff), one expression per FOM input"
    )
    black_box: BlackBoxSection | None = None
    synthesize: SynthesizeSection | None = None
    sample_time: Expr | None = Field(
        default=None,
        description="the period (s) at which the controller runs on the robot; validation then "
        "also simulates the emitted controller under zero-order hold at this period (sampled "
        "evidence: the certificate itself is continuous-time)",
    )


class StartSection(_Strict):
    """The FOM start: one state or a box of states."""

    point: list[Expr] | None = None
    box: list[Interval] | None = None
    goal: list[Expr] | None = Field(
        default=None,
        description="the ROM point y the desired controller steers to; the nominal run from "
        "'point' is checked to reach it inside the workspace Y",
    )
    goal_tolerance: Expr | None = Field(
        default=None,
        description="distance to the goal counted as reached (default: 2% of the diagonal of Y)",
    )
    horizon: Expr | None = Field(
        default=None,
        description="seconds the nominal run from 'point' is simulated (default: the "
        "validation horizon, 10 s unless --horizon says otherwise)",
    )


class ErrorCoordinateEntry(_Strict):
    """One tracking-error coordinate z_i = T_i(x, r, r_ff) with its bound |z_i| <= bound."""

    name: Name
    expr: Expr
    bound: Expr


class LmiOptions(_Strict):
    lambda_samples: int = Field(default=40, ge=3, le=2000)
    solver: Literal["clarabel", "scs"] = "clarabel"


class LocalOptions(LmiOptions):
    sector: Literal["norm", "rows"] = Field(
        default="norm",
        description="norm: ||phi|| <= L ||z|| (+ L_w ||w||); rows: |phi_i| <= sum_j L_ij |z_j| "
        "(+ w terms) with L_ij = sup |d phi_i/d z_j|, one S-procedure multiplier per row (tighter "
        "when rows couple few coordinates; looser for a polynomial remainder, which the norm "
        "form bounds by its secant along [0, z]; more bounds)",
    )


class SosOptions(_Strict):
    degree: int = Field(default=2, ge=2, le=8)
    lambda_samples: int = Field(default=20, ge=3, le=2000)
    solver: Literal["clarabel", "scs"] = "clarabel"


class EmpiricalOptions(_Strict):
    trajectories: int = Field(default=50, ge=1, le=100000)
    horizon: Expr = "10"


class CertificateSection(_Strict):
    """The certificate route and its domain (docs/method.md, sections 3 and 4)."""

    route: Literal["lmi", "local", "sos", "empirical"] = Field(
        description="the route that proves the certificate ('given', a declared V, is not "
        "implemented yet)"
    )
    workspace: dict[Name, Interval] = Field(description="the box Y for y: name -> [lower, upper]")
    error_coordinates: list[ErrorCoordinateEntry] | None = None
    chart: dict[Name, Expr] | None = Field(
        default=None,
        description="local route: FOM states on an invariant manifold, each as a function of "
        "the other states (e.g. qw: sqrt(1 - qx**2 - qy**2 - qz**2) for a unit quaternion)",
    )
    disturbance_bound: Expr | None = Field(
        default=None,
        description="local route: the box |w_i| <= bound over which a remainder that depends "
        "on w is sector-bounded (checked against the certified bound on ||w||)",
    )
    mu: Expr = Field(default="auto", description="mu > 0 in eq. B, or 'auto'")
    lmi: LmiOptions | None = None
    local: LocalOptions | None = None
    sos: SosOptions | None = None
    empirical: EmpiricalOptions | None = None


class ProblemFile(_Strict):
    """A romsynth problem file."""

    name: Annotated[
        str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]{0,63}$", description="short identifier")
    ]
    description: str = ""
    parameters: dict[Name, Expr] = Field(default_factory=dict)
    definitions: dict[Name, Expr | list[Expr] | list[list[Expr]]] = Field(default_factory=dict)
    fom: FomSection
    rom: RomSection
    safety: SafetySection
    interface: InterfaceSection
    start: StartSection
    certificate: CertificateSection
    units: dict[Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$")], UnitText] = Field(
        default_factory=dict,
        description="units of the time 't' and of FOM or ROM state names, for the report's axes "
        "(e.g. {t: s, y1: m, vx: m/s})",
    )

"""The typed problem: what the user declared, as exact sympy objects.

Produced by :func:`romsynth.spec.build.load_problem`; read by every later stage. All
numbers are exact (sympy ``Rational`` or exact constants such as ``pi``); parameters are
already substituted by their values. Vectors are ``n x 1`` immutable matrices.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

__all__ = [
    "ProblemSource",
    "FullOrderModel",
    "ReducedOrderModel",
    "Constraint",
    "Combination",
    "FilterChoice",
    "SafetySpec",
    "InterfaceSpec",
    "SynthesisRequest",
    "StartSpec",
    "ErrorCoordinate",
    "WorkspaceBox",
    "CertificateSpec",
    "Problem",
]

Matrix = sp.ImmutableMatrix
Symbols = tuple[sp.Symbol, ...]


@dataclass(frozen=True)
class ProblemSource:
    """Where the problem came from: the file path, its bytes' SHA-256 and size."""

    path: str
    sha256: str
    size: int


@dataclass(frozen=True)
class FullOrderModel:
    """The FOM xdot = F(x, u) (eq. full-order-dyn)."""

    states: Symbols
    inputs: Symbols
    dynamics: Matrix


@dataclass(frozen=True)
class ReducedOrderModel:
    """The idealized ROM ydot = f(y) + g(y) v with the projections y = pi(x), v = psi(x).

    Attributes
    ----------
    states, inputs
        The ROM state y and input v symbols.
    state_projection
        pi(x), an ``n x 1`` matrix in the FOM state.
    control_projection
        psi(x), an ``m x 1`` matrix in the FOM state.
    drift
        f(y), ``n x 1`` in y.
    actuation
        g(y), ``n x m`` in y.
    """

    states: Symbols
    inputs: Symbols
    state_projection: Matrix
    control_projection: Matrix
    drift: Matrix
    actuation: Matrix


@dataclass(frozen=True)
class Constraint:
    """One safety constraint h_i(y) >= 0."""

    name: str
    h: sp.Expr


@dataclass(frozen=True)
class Combination:
    """How several constraints are combined: ``single`` or ``log_sum_exp`` with sharpness k."""

    method: str
    sharpness: sp.Expr | None


@dataclass(frozen=True)
class FilterChoice:
    """The declared filter kind and smoothing parameter tau (None for ``qp``)."""

    kind: str
    tau: sp.Expr | None

    @property
    def smooth(self) -> bool:
        return self.kind != "qp"


@dataclass(frozen=True)
class SafetySpec:
    """Constraints, desired controller kappa_d(y) and the gains of eq. (issf-rom)."""

    constraints: tuple[Constraint, ...]
    combination: Combination
    desired: Matrix
    filter: FilterChoice
    alpha: sp.Expr
    epsilon: sp.Expr
    sigma: sp.Expr | None


@dataclass(frozen=True)
class SynthesisRequest:
    """``interface.synthesize``: the method and its exact options (None when not given)."""

    method: str
    gain: sp.Expr | Matrix | None = None
    state_weight: Matrix | None = None
    input_weight: Matrix | None = None
    max_effort: sp.Expr | None = None
    decay: sp.Expr | None = None


@dataclass(frozen=True)
class InterfaceSpec:
    """The interface u = k(x, r, r_ff) (Definition 1).

    ``control`` is None for a black-box interface (a Python callable named on the
    command line) and, until synthesis has run, for a synthesized one (``synthesis``).
    """

    reference: Symbols
    feedforward: Symbols | None
    control: Matrix | None
    black_box: bool
    description: str = ""
    synthesis: SynthesisRequest | None = None
    sample_time: sp.Expr | None = None


@dataclass(frozen=True)
class StartSpec:
    """A start state (``point``) or a box of start states (``box``: (lower, upper) pairs)."""

    point: tuple[sp.Expr, ...] | None
    box: tuple[tuple[sp.Expr, sp.Expr], ...] | None
    goal: tuple[sp.Expr, ...] | None = None
    goal_tolerance: sp.Expr | None = None
    horizon: sp.Expr | None = None


@dataclass(frozen=True)
class ErrorCoordinate:
    """A tracking-error coordinate z_i = T_i(x, r, r_ff), declared with |z_i| <= bound."""

    symbol: sp.Symbol
    expr: sp.Expr
    bound: sp.Expr


@dataclass(frozen=True)
class WorkspaceBox:
    """The workspace box Y for the ROM state y."""

    symbols: Symbols
    lower: tuple[sp.Expr, ...]
    upper: tuple[sp.Expr, ...]


@dataclass(frozen=True)
class CertificateSpec:
    """The certificate route, its domain and options."""

    route: str
    workspace: WorkspaceBox
    error_coordinates: tuple[ErrorCoordinate, ...] | None
    mu: sp.Expr | None
    options: tuple[tuple[str, object], ...]
    chart: tuple[tuple[sp.Symbol, sp.Expr], ...] | None = None
    disturbance_bound: sp.Expr | None = None

    def option(self, key: str, default: object = None) -> object:
        return dict(self.options).get(key, default)


@dataclass(frozen=True)
class Problem:
    """A validated problem: every expression exact, every shape and dependency checked."""

    name: str
    description: str
    source: ProblemSource
    parameters: tuple[tuple[str, sp.Expr], ...]
    fom: FullOrderModel
    rom: ReducedOrderModel
    safety: SafetySpec
    interface: InterfaceSpec
    start: StartSpec
    certificate: CertificateSpec
    units: tuple[tuple[str, str], ...] = ()

    def unit(self, name: str) -> str | None:
        """The declared unit of ``name`` (``t`` or a state), or None."""
        return dict(self.units).get(name)

"""The stage contract: a frozen context of typed products, and stages that extend it.

In the spirit of cvxpy's ``Reduction``/``Chain``: a stage is a small object with

- ``name``: what the progress line and a refusal call it;
- ``accepts(ctx) -> Refusal | None``: whether it can run on this context (a refusal is a
  failing :class:`~romsynth.certificate.records.Condition` with the reason, recorded in
  the certificate; the chain stops there);
- ``apply(ctx) -> Applied``: a *new* frozen context with the products it built, and the
  conditions it established.

:func:`run_chain` runs stages in order, appends their conditions and stops after the
first stage that refuses or establishes a failing condition (every later stage depends
on the earlier ones holding). Each product is built exactly once per run:
:meth:`Context.with_products` refuses to set a product twice, so a stage that needs
the ROM filter reads ``ctx.rom_filter`` instead of rebuilding it.

The products, in pipeline order (each a frozen dataclass of its stage's module):
``problem`` (the problem with its interface synthesized when asked), ``interface`` (the
interface record), ``model`` (:class:`~romsynth.model.symbolic.SymbolicModel`),
``rom_filter`` (:class:`~romsynth.filters.rom.RomFilter`), ``route`` (the chosen
:class:`~romsynth.routes.protocol.Route`), ``dynamics`` (the error dynamics),
``sector``, ``candidates`` (the checked answers of the lambda sweep),
``theorem`` (:class:`~romsynth.theorem.search.TheoremResult`: the chosen simulation
function, bounds, beta, mu, c), ``scope`` (:class:`~romsynth.theorem.stage.ScopeResult`:
invariance of Y and the strength), and after certification ``validation`` and ``code``.
"""

from __future__ import annotations

# core is the first stage: the certificate's Condition and Quantity records are duck-typed
# here (``holds``, ``title``, ``label``, ``detail``, ``name``), never imported
import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

__all__ = [
    "PRODUCTS",
    "Applied",
    "CertifyOptions",
    "Context",
    "Progress",
    "Refusal",
    "Stage",
    "run_chain",
]

Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    return None


@dataclass(frozen=True)
class CertifyOptions:
    """Budgets and choices of a certify run (the one place their defaults are written).

    The CLI's flags and :func:`romsynth.certify` default to these values. Whether the
    validation, code and report stages run is the caller's choice (``romsynth.certify``'s
    ``validate``, ``code``, ``report``), not an option of the certifying stages.
    """

    # the box budget decides (reproducible whatever the machine's load); the time limit is
    # only a safety net
    bound_time: float = 60.0
    bound_boxes: int = 3000
    bound_rel_tol: float = 1e-2
    validation_starts: int = 24
    validation_horizon: float = 10.0
    candidates: int = 7
    command: str = ""

    @property
    def budget(self) -> dict[str, float | int]:
        """The sound bounder's budget (``time_limit``, ``max_boxes``, ``rel_tol``)."""
        return {
            "time_limit": self.bound_time,
            "max_boxes": self.bound_boxes,
            "rel_tol": self.bound_rel_tol,
        }


#: The typed products a context can hold, in pipeline order.
PRODUCTS = (
    "interface",
    "model",
    "rom_filter",
    "route",
    "dynamics",
    "sector",
    "candidates",
    "theorem",
    "scope",
    "validation",
    "code",
)


@dataclass(frozen=True)
class Context:
    """What the stages of one run have built so far (frozen; stages return new ones).

    ``problem`` is the problem the later stages work on (its interface synthesized when
    the file asks for that); ``declared`` is the problem as loaded. ``conditions`` and
    ``constants`` are the certificate's records, in the order the stages established
    them.
    """

    problem: Any
    options: CertifyOptions = field(default_factory=CertifyOptions)
    progress: Progress = _quiet
    black_box: Callable | None = None
    declared: Any = None
    interface: Any = None
    model: Any = None
    rom_filter: Any = None
    route: Any = None
    dynamics: Any = None
    sector: Any = None
    candidates: Any = None
    theorem: Any = None
    scope: Any = None
    validation: Any = None
    code: Any = None
    conditions: tuple[Any, ...] = ()  # certificate Conditions
    constants: tuple[Any, ...] = ()  # certificate Quantities
    started: float = field(default_factory=time.perf_counter)

    def with_products(self, **products: Any) -> Context:
        """A new context with these products; a product already built is never rebuilt."""
        for name, value in products.items():
            if name not in PRODUCTS and name != "problem":
                raise TypeError(f"{name!r} is not a product of the pipeline")
            if name != "problem" and getattr(self, name) is not None:
                raise RuntimeError(f"the product {name!r} was already built in this run")
            if value is None:
                raise ValueError(f"a stage returned no {name!r}")
        return dataclasses.replace(self, **products)

    def recording(self, conditions: Sequence[Any] = (), constants: Sequence[Any] = ()) -> Context:
        """A new context with these conditions and constants appended (and reported)."""
        for c in conditions:
            mark = "holds" if c.holds else "FAILS"
            self.progress(f"  [{mark}] {c.title} ({c.label}) {c.detail}")
        return dataclasses.replace(
            self,
            conditions=self.conditions + tuple(conditions),
            constants=self.constants + tuple(constants),
        )

    def stage(self, text: str) -> None:
        """A timed progress line (``[  1.23 s] text``)."""
        self.progress(f"[{time.perf_counter() - self.started:6.2f} s] {text}")

    def constant(self, name: str) -> Any:
        return next((q for q in self.constants if q.name == name), None)

    @property
    def failed(self) -> bool:
        """Whether a condition established so far fails."""
        return any(not c.holds for c in self.conditions)


@dataclass(frozen=True)
class Refusal:
    """Why a stage cannot run here: the failing condition, recorded in the certificate."""

    condition: Any  # a failing certificate Condition

    def __post_init__(self) -> None:
        if self.condition.holds:
            raise ValueError("a refusal records a condition that fails")


@dataclass(frozen=True)
class Applied:
    """What a stage returns: the new context, the conditions and constants it established."""

    context: Context
    conditions: tuple[Any, ...] = ()
    constants: tuple[Any, ...] = ()


class Stage(Protocol):
    """One stage of the pipeline (module docstring)."""

    name: str

    def accepts(self, ctx: Context) -> Refusal | None: ...

    def apply(self, ctx: Context) -> Applied: ...


def run_chain(stages: Sequence[Stage], ctx: Context) -> Context:
    """Run ``stages`` in order; stop after a refusal or a failing condition.

    Returns the last context: every product built and every condition established, the
    failing one last when the chain stopped early.
    """
    for stage in stages:
        refusal = stage.accepts(ctx)
        if refusal is not None:
            return ctx.recording([refusal.condition])
        applied = stage.apply(ctx)
        ctx = applied.context.recording(applied.conditions, applied.constants)
        if any(not c.holds for c in applied.conditions):
            return ctx
    return ctx

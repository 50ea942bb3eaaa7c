"""romsynth: safety-critical controller synthesis with reduced-order models.

The pipeline follows Cohen et al., "Safety-Critical Controller Synthesis with
Reduced-Order Models": a problem file declares the full-order model (FOM), the
projections pi and psi, the idealized ROM (f, g), a safety constraint and an
interface; romsynth derives the discrepancy d, builds a simulation function,
checks the gain condition of Theorem 2 and writes a certificate.

Library use (:mod:`romsynth.api`, one function per command)::

    import romsynth

    result = romsynth.certify("problems/double_integrator.yaml", out="reports/di")
    print(result.certificate.status)   # certified, not_certified, empirical, ...
    report = romsynth.verify(result.folder)

The names are imported when first used, so ``import romsynth`` loads no solver, no
sympy and no casadi. ``romsynth.verify`` and ``romsynth.emit`` are also the
sub-packages of those stages; calling them calls :func:`romsynth.api.verify` and
:func:`romsynth.api.emit`.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import Any

__version__ = "0.1.0"

__all__ = [
    "certify",
    "load_problem",
    "verify",
    "simulate",
    "emit",
    "write_report",
    "inspect_problem",
    "schema",
    "CertifyOptions",
    "CertifyResult",
    "SimulateResult",
    "EmitResult",
    "__version__",
]

#: the API names that are also sub-packages (stages) of romsynth
_CALLABLE_PACKAGES = ("verify", "emit")


class _CallablePackage(types.ModuleType):
    """A stage sub-package that is also the API function of the same name."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        from romsynth import api

        return getattr(api, self.__name__.rpartition(".")[2])(*args, **kwargs)


class _Package(types.ModuleType):
    """romsynth itself: ``romsynth.verify`` and ``romsynth.emit`` stay callable whichever
    way their sub-package is imported (the import system sets them on this module)."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _CALLABLE_PACKAGES and type(value) is types.ModuleType:
            value.__class__ = _CallablePackage
        super().__setattr__(name, value)


def __getattr__(name: str) -> Any:
    """Import the API names when first used (``import romsynth`` stays cheap)."""
    if name in _CALLABLE_PACKAGES:
        return importlib.import_module(f"{__name__}.{name}")
    if name in __all__:
        return getattr(importlib.import_module(f"{__name__}.api"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


sys.modules[__name__].__class__ = _Package

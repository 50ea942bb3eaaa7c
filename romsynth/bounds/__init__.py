"""Sound bounds over boxes (ball arithmetic with subdivision) for the certification pipeline.

See :mod:`romsynth.bounds.interval` for the method and docs/method.md, section 4.
"""

from romsynth.bounds.box import Box
from romsynth.bounds.compiler import (
    FloatFunction,
    IntervalProgram,
    UnsupportedExpressionError,
    compile_interval,
)
from romsynth.bounds.ellipsoid import Ellipsoid, EllipsoidMap, ellipsoid_map
from romsynth.bounds.enclosure import (
    BoxEnclosure,
    InconsistentAlternativesError,
    VectorEnclosure,
)
from romsynth.bounds.interval import (
    Bound,
    Extremum,
    SearchOptions,
    inf,
    sup,
    sup_abs,
    sup_norm,
    sup_spectral_norm,
)

__all__ = [
    "Bound",
    "Box",
    "BoxEnclosure",
    "Ellipsoid",
    "EllipsoidMap",
    "Extremum",
    "FloatFunction",
    "InconsistentAlternativesError",
    "IntervalProgram",
    "SearchOptions",
    "UnsupportedExpressionError",
    "VectorEnclosure",
    "compile_interval",
    "ellipsoid_map",
    "inf",
    "sup",
    "sup_abs",
    "sup_norm",
    "sup_spectral_norm",
]

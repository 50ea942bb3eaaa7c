"""The domain of one bound: a box, region constraints and an optional ellipsoid.

``Domain.build`` turns the public arguments into what the search runs on: the box of the
search (the ellipsoid's coordinates replaced by unit-ball coordinates ``u``), the region
constraints (substituted), the unit-ball region, and the maps back to the caller's
coordinates for the witness.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy

from romsynth.bounds._search import BallRegion, Region, Regions
from romsynth.bounds.box import Box
from romsynth.bounds.ellipsoid import Ellipsoid, EllipsoidMap, ellipsoid_map

RegionSpec = tuple[sympy.Expr, float | sympy.Expr] | None
# sampled points are kept this far inside the ellipsoid's unit-ball image
_SAMPLE_SHRINK = 1e-9


def region_specs(region: RegionSpec, regions: Sequence[RegionSpec]) -> list[tuple]:
    """``region`` (if any) followed by ``regions``, each checked to be a pair ``(g, c)``."""
    if isinstance(regions, str | sympy.Basic) or not isinstance(regions, Sequence):
        raise TypeError("regions must be a sequence of (g, c) pairs")
    if len(regions) == 2 and isinstance(regions[0], sympy.Basic | int | float):
        raise TypeError("regions must be a sequence of (g, c) pairs: use region=(g, c) for one")
    specs = ([region] if region is not None else []) + list(regions)
    for spec in specs:
        if not (isinstance(spec, tuple | list) and len(spec) == 2):
            raise TypeError(f"each region must be a pair (g, c), got {spec!r}")
    return [tuple(spec) for spec in specs]


@dataclass(frozen=True)
class Domain:
    """What the search runs on, and how to report its points in the caller's coordinates.

    Attributes
    ----------
    box : Box
        The search box (the caller's box, or with the ellipsoid symbols replaced by ``u``).
    allowed : frozenset
        Symbols the caller's expressions may use (box symbols and ellipsoid symbols).
    specs : tuple
        Region pairs ``(g, c)`` in the caller's symbols.
    mapping : EllipsoidMap or None
    """

    caller_box: Box
    box: Box
    allowed: frozenset
    specs: tuple
    mapping: EllipsoidMap | None

    @classmethod
    def build(
        cls,
        box: Box,
        region: RegionSpec,
        regions: Sequence[RegionSpec],
        ellipsoid: Ellipsoid | tuple | None,
    ) -> Domain:
        if not isinstance(box, Box):
            raise TypeError(f"box must be a Box, got {type(box).__name__}")
        specs = tuple(region_specs(region, regions))
        if ellipsoid is None:
            return cls(box, box, frozenset(box.symbols), specs, None)
        ell = Ellipsoid.from_spec(ellipsoid)
        names = {s.name for s in box.symbols} | {z.name for z in ell.symbols}
        prefix = "_u"
        while any(f"{prefix}{z.name}" in names for z in ell.symbols):
            prefix += "_"
        mapping = ellipsoid_map(ell, prefix)
        kept = [i for i, s in enumerate(box.symbols) if s not in ell.symbols]
        search = Box(
            tuple(box.symbols[i] for i in kept) + mapping.u,
            tuple(box.lower[i] for i in kept) + (-1.0,) * len(mapping.u),
            tuple(box.upper[i] for i in kept) + (1.0,) * len(mapping.u),
        )
        allowed = frozenset(box.symbols) | frozenset(ell.symbols)
        return cls(box, search, allowed, specs, mapping)

    # -- expressions ------------------------------------------------------------------------
    def substitute(self, expr: sympy.Basic) -> sympy.Basic:
        """The caller's expression in the search coordinates."""
        return expr if self.mapping is None else self.mapping.substitute(expr)

    # -- regions ----------------------------------------------------------------------------
    def regions(self, affine: bool) -> Regions | None:
        """Every region constraint of the search (None when there is none)."""
        from romsynth.bounds.interval import _as_expr

        parts: list[Region | BallRegion] = []
        for g, c in self.specs:
            g = self.substitute(_as_expr(g))
            parts.append(Region(g, c, self.box.symbols, affine))
        if self.mapping is not None:
            parts += self._ellipsoid_regions(affine)
        return Regions(parts) if parts else None

    def _ellipsoid_regions(self, affine: bool) -> list[Region | BallRegion]:
        mapping = self.mapping
        ell = mapping.ellipsoid
        k = len(mapping.u)
        start = self.box.dim - k
        indices = tuple(range(start, self.box.dim))
        M = mapping.matrix()
        P = np.array([[float(v) for v in row] for row in ell.P])
        beta = float(ell.beta)

        def inside(points: np.ndarray) -> np.ndarray:
            z = points[:, start:] @ M.T
            with np.errstate(all="ignore"):
                return np.einsum("ni,ij,nj->n", z, P, z) <= beta

        shrink = (1 - _SAMPLE_SHRINK) / (1 + mapping.scale)
        parts: list[Region | BallRegion] = [BallRegion(indices, inside, shrink)]
        # ellipsoid coordinates that are also box coordinates keep their box sides, as
        # linear constraints on u (exact rational coefficients)
        image = mapping.substitution
        for s, lo, hi in zip(
            self.caller_box.symbols, self.caller_box.lower, self.caller_box.upper, strict=True
        ):
            if s in image:
                parts.append(Region(image[s] - sympy.Rational(lo), 0, self.box.symbols, affine))
                parts.append(Region(sympy.Rational(hi) - image[s], 0, self.box.symbols, affine))
        return parts

    # -- points -----------------------------------------------------------------------------
    @property
    def witness_symbols(self) -> tuple[sympy.Symbol, ...]:
        """Order of the reported witness: box symbols, then ellipsoid symbols not in the box."""
        if self.mapping is None:
            return self.caller_box.symbols
        extra = tuple(z for z in self.mapping.ellipsoid.symbols if z not in self.caller_box.symbols)
        return self.caller_box.symbols + extra

    def witness(self, point: tuple[float, ...]) -> tuple[float, ...]:
        """A search point in the caller's coordinates (``witness_symbols`` order)."""
        if self.mapping is None or not point:
            return point
        values = dict(zip(self.box.symbols, point, strict=True))
        z = self.mapping.to_original(np.array([values[u] for u in self.mapping.u]))
        values.update(zip(self.mapping.ellipsoid.symbols, (float(v) for v in z), strict=True))
        return tuple(float(values[s]) for s in self.witness_symbols)

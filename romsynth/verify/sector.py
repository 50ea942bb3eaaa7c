"""The local route's sector bound on the remainder phi, re-bounded (docs/method.md, sec. 3).

Claims re-checked:

- ``sector_bound`` (norm form): ||phi(z)|| <= L ||z|| on D, from phi(z) = M(z) z with M
  the mean of d phi/dz along [0, z] (or sup ||d phi/dz||), re-bounded by verify's own
  evaluator (``romsynth.verify.enclose``) over the declared coordinate box;
- ``sector_bound``, ``sector_bound_w`` (remainder in w): ||phi|| <= L ||z|| + L_w ||w|| on
  D x {|w_i| <= w_bound} (mean value theorem on the convex box);
- ``sector_bound``, ``sector_bound_w`` (``local: {sector: rows}``): every claimed entry
  L_ij >= sup |d phi_i / d z_j| (and Lw_ik for w); an identically zero derivative is 0;
- the sector condition shows the confirmed constant (L, or the largest row entry, which
  must equal ``L_rows_max``).

The sector LMIs built from these constants are re-checked in ``romsynth.verify.lmis``.
Mirrors ``romsynth.routes.local.sector_bound`` (which uses ``romsynth.bounds``).
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction
from typing import TYPE_CHECKING

import sympy as sp

from romsynth.verify import claims
from romsynth.verify.rational import parse_fraction, rational_below
from romsynth.verify.session import VERIFY_BOXES, VERIFY_TIME, Session

if TYPE_CHECKING:
    from romsynth.verify.dynamics import Dynamics

__all__ = ["bound_remainder", "check_sector_record"]

_BOXES = 20_000  # the box budget of the shared bounder's default: re-bounds are never coarser


def bound_remainder(
    ck: Session, dyn: Dynamics, w: list, on_w: bool, bound_sector: bool, w_bound
) -> Dynamics:
    """``dyn`` with its remainder's confirmed sector (0 when not bounded or phi = 0)."""
    z, phi = list(dyn.symbols), dyn.phi
    if bound_sector and row_certificate(ck):
        return _row_sector(ck, dyn, z, w, w_bound)
    if not bound_sector or phi.applyfunc(sp.simplify).is_zero_matrix:
        return dataclasses.replace(dyn, sector=Fraction(0))
    if on_w:
        return _joint_sector(ck, dyn, phi, z, w, dyn.bounds, w_bound)
    return dataclasses.replace(dyn, sector=_z_sector(ck, phi, z, dyn.bounds))


def _symmetric_box(symbols: list, bounds: list) -> dict:
    """{s: (-top, top)} with top a rational >= each bound."""
    from romsynth.verify.enclose import enclosing_interval

    box = {}
    for s, b in zip(symbols, bounds, strict=True):
        top = enclosing_interval(b)[1]
        box[s] = (-top, top)
    return box


def _z_sector(ck: Session, phi: sp.Matrix, z: list, bounds) -> Fraction | None:
    """phi(z) = M(z) z with M the mean of d phi/dz along [0, z] (or sup ||d phi/dz||)."""
    from romsynth.verify.enclose import sup_spectral_norm

    if all(e.is_polynomial(*z) for e in phi):
        s = sp.Symbol("_t", positive=True)
        jac = phi.jacobian(z).subs({zi: s * zi for zi in z}, simultaneous=True)
        M = jac.applyfunc(lambda e: sp.integrate(sp.expand(e), (s, 0, 1)))
    else:
        M = phi.jacobian(z)
    box = _symmetric_box(z, bounds)
    claim = ck.optional("L")
    result = sup_spectral_norm(M, box, time_limit=VERIFY_TIME, max_boxes=_BOXES, target=claim)
    return _confirm_sector(ck, "L", "sup ||phi||/||z||", result)


def _confirm_sector(ck: Session, name: str, what: str, result) -> Fraction | None:
    claimed = ck.optional(name)
    holds = result.upper is not None and claimed is not None and Fraction(result.upper) <= claimed
    shown = None if claimed is None else float(claimed)
    upper = None if result.upper is None else float(result.upper)
    ck.require(
        "sector_bound" if name == "L" else "sector_bound_w",
        holds,
        f"re-bounded: {what} <= {upper} <= claimed {name} = {shown}"
        if holds
        else f"cannot confirm the claimed sector bound {name} = {shown}: the recomputed sound "
        f"bound is {upper} (sampled {result.sampled})",
    )
    return claimed


def _joint_sector(ck: Session, dyn: Dynamics, phi, z, w, bounds, w_bound) -> Dynamics:
    """||phi|| <= L ||z|| + L_w ||w|| on D x {|w_i| <= w_bound} (mean value theorem)."""
    from romsynth.verify.enclose import sup_spectral_norm

    if w_bound is None:
        raise ValueError("the remainder depends on w but no disturbance_bound is declared")
    wmax = float(w_bound)
    box = _symmetric_box(list(z) + list(w), list(bounds) + [w_bound] * len(w))
    budget = {"time_limit": VERIFY_TIME, "max_boxes": _BOXES}
    Lz = sup_spectral_norm(phi.jacobian(z), box, target=ck.optional("L"), **budget)
    Lw = sup_spectral_norm(phi.jacobian(w), box, target=ck.optional("L_w"), **budget)
    return dataclasses.replace(
        dyn,
        sector=_confirm_sector(ck, "L", "sup ||d phi/dz||", Lz),
        sector_w=_confirm_sector(ck, "L_w", "sup ||d phi/dw||", Lw),
        w_bound=Fraction(wmax),
    )


def row_certificate(ck: Session) -> bool:
    """The certificate records the row-wise sector bound (``local: {sector: rows}``): the
    matrix ``L_rows`` or lyap2's multipliers ``taus``."""
    condition = ck.cert.condition("lyap2")
    taus = condition is not None and "taus" in condition.exact
    return "L_rows" in ck.records["matrices"] or taus


def _claimed_rows(ck: Session, p: int, q: int) -> list[list[Fraction]]:
    """The exact p x (p + q) matrix L_rows of the certificate (z columns, then w columns)."""
    rows = (ck.records["matrices"].get("L_rows") or {}).get("exact")
    shape_ok = (
        isinstance(rows, list)
        and len(rows) == p
        and all(isinstance(row, list) and len(row) == p + q for row in rows)
    )
    if not shape_ok:
        ck.require(
            "sector_bound",
            False,
            f"the certificate has no exact {p}x{p + q} matrix L_rows (one row per phi_i, "
            f"{p} z columns" + (f" then {q} w columns)" if q else ")"),
        )
    return [
        [parse_fraction(v, f"L_rows[{i}][{j}]") for j, v in enumerate(row)]
        for i, row in enumerate(rows)
    ]


def _row_sector(ck: Session, dyn: Dynamics, z: list, w: list, w_bound) -> Dynamics:
    """|phi_i| <= sum_j L_ij |z_j| + sum_k Lw_ik |w_k| on D (x {|w_k| <= w_bound}).

    The scalar mean value theorem on the convex box, with phi(0, 0) = 0: every claimed entry
    must be >= a recomputed sound bound of sup |d phi_i / d z_j| (resp. w_k). The record
    ``matrices.L_rows`` has one row per phi_i: the z columns, then the w columns (present
    only when phi depends on w); an entry whose derivative is identically 0 is recorded 0.
    """
    p, q = len(z), len(w)
    rows = _claimed_rows(ck, p, q)
    if q and w_bound is None:
        ck.require("sector_bound_w", False, "the remainder depends on w but no disturbance_bound")
    wmax = sp.S(w_bound) if q else sp.Integer(0)  # a loaded number, never text
    box = _symmetric_box(list(z) + list(w), list(dyn.bounds) + [wmax] * q)
    phi = dyn.phi
    Lz = _confirm_rows(ck, ("sector_bound", "L", "z"), phi, z, [r[:p] for r in rows], box)
    Lw = (
        _confirm_rows(ck, ("sector_bound_w", "Lw", "w"), phi, w, [r[p:] for r in rows], box)
        if q
        else tuple(() for _ in range(p))
    )
    return dataclasses.replace(
        dyn,
        rows=(Lz, Lw),
        sector=max((v for row in Lz + Lw for v in row), default=Fraction(0)),
        w_bound=rational_below(wmax) if q else None,
    )


def _entry_bound(d: sp.Expr, box: dict, claim: Fraction):
    """verify's sound bound of sup |d| over the box, tightened before rejecting a claim."""
    from romsynth.verify.enclose import sup_abs

    def bound(rel_tol: float):
        return sup_abs(
            d, box, time_limit=VERIFY_TIME, max_boxes=VERIFY_BOXES, rel_tol=rel_tol, target=claim
        )

    result = bound(1e-3)
    if result.upper is None or Fraction(result.upper) > claim:
        result = bound(1e-7)  # tighter before rejecting a close claim
    return result


def _reject_entry(ck: Session, key: str, entry: str, claim: Fraction, result, why: str) -> None:
    """The entry's claim is not confirmed: fail, with both numbers and the reason."""
    upper = None if result.upper is None else float(result.upper)
    if result.sampled is not None and result.sampled > float(claim):
        why = (
            f"violated: {why} reaches {result.sampled:.6g} at "
            f"{tuple(round(v, 6) for v in result.witness)}"
        )
    else:
        why = f"not confirmed: the sound bound is {upper}"
    ck.require(
        key,
        False,
        f"{entry}: claimed {float(claim):.6g}, recomputed sound bound "
        f"{'none' if upper is None else f'{upper:.6g}'} ({why})",
    )


def _confirm_entry(ck: Session, key: str, entry: str, what: str, d: sp.Expr, claim, box):
    """None when d is identically 0 (claimed 0), else (ratio, entry, upper, claim)."""
    if d == 0:
        if claim != 0:
            ck.require(
                key,
                False,
                f"{entry}: the derivative is identically 0, so the entry is recorded "
                f"0, but the certificate claims {float(claim):.6g}",
            )
        return None
    result = _entry_bound(d, box, claim)
    holds = result.upper is not None and Fraction(float(result.upper)) <= claim
    if not holds and claim == 0 and sp.simplify(d) == 0:
        return None  # identically 0 once simplified: 0 is exact
    if not holds:
        _reject_entry(ck, key, entry, claim, result, what)
    ratio = Fraction(result.upper) / claim if claim else Fraction(0)
    return ratio, entry, float(result.upper), claim


def _confirm_rows(
    ck: Session, names: tuple[str, str, str], phi: sp.Matrix, variables: list, rows, box
) -> tuple[tuple[Fraction, ...], ...]:
    """Every claimed entry >= the recomputed sound bound of sup |d phi_i / d v_j| (one record;
    the first failing entry is named with both numbers). ``names``: the check's key, the
    matrix's name and the variables' name."""
    key, name, var = names
    bounded, zeros, worst = 0, 0, None
    for i, e in enumerate(phi):
        for j, s in enumerate(variables):
            d = sp.diff(e, s)
            d = sp.expand(d) if d.is_polynomial(*box) else d
            entry = f"{name}[{i},{j}] (d phi_{i} / d {s.name})"
            found = _confirm_entry(ck, key, entry, f"|d phi_{i} / d {s.name}|", d, rows[i][j], box)
            if found is None:
                zeros += 1
                continue
            bounded += 1
            if worst is None or found[0] > worst[0]:
                worst = found
    detail = (
        f"re-bounded entry by entry: {bounded} entries sup |d phi_i / d {var}_j| "
        f"<= claimed {name}_ij"
        + (f", {zeros} identically 0 (claimed 0)" if zeros else "")
        + (f"; closest {worst[1]}: {worst[2]:.6g} <= {float(worst[3]):.6g}" if worst else "")
    )
    ck.record(key, True, detail)
    return tuple(tuple(row) for row in rows)


def check_sector_record(ck: Session, dyn: Dynamics) -> None:
    """The sector condition shows the confirmed constant (L, or the largest row entry)."""
    if ck.cert.condition("sector_bound") is None:
        return
    if dyn.rows is not None:
        largest = max((v for row in dyn.rows[0] + dyn.rows[1] for v in row), default=Fraction(0))
        if ck.cert.constant("L_rows_max") is not None:
            ck.same("L_rows_max", largest, "max_ij L_ij")
        claims.compare_condition(ck, "sector_bound", largest, None)
    elif dyn.sector is not None and ck.cert.constant("L") is not None:
        claims.compare_condition(ck, "sector_bound", ck.constant("L"), None)

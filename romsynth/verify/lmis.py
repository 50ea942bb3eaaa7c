"""The Lyapunov claims, decided exactly: eq. (lyap1) and eq. (lyap2) for the recorded data.

Claims re-checked, with the certificate's exact P, lambda, gamma, rho and margins:

- ``P_symmetric``, ``P_positive_definite``: V = z'Pz >= 0 with Omega_beta bounded
  (Definition 1), P > 0 by Sylvester's criterion on exact minors;
- ``lyap2`` (eq. (lyap2)): [[A'P + PA + lambda P, PE], [E'P, -gamma I]] <= -margin I, or
  A'P + PA + lambda P <= -margin I when w vanishes; on the local route the S-procedure
  form with the confirmed sector L (and L_w) and the multiplier tau, or the row-wise form
  with the confirmed entries L_ij and one multiplier tau_i >= 0 per row
  (``sector_multipliers``);
- ``lyap1`` (eq. (lyap1)): P - rho C'C >= margin I;
- ``lyap1_margin``, ``lyap2_margin``: a margin shown is (to :data:`MARGIN_REL_TOL`) the
  margin, not a weaker number;
- SOS route: ``V_polynomial``, ``gram_*``, ``multipliers``: V - z'Pz = m'Gm and
  -grad V . (f + E w) - lambda V + gamma ||w||^2 - sum_i s_i (b_i^2 - z_i^2) = m'Gm as
  exact polynomial identities over QQ, every Gram matrix symmetric and >= its recorded
  margin I (exact symmetric elimination).

Mirrors ``romsynth.routes.lmi`` / ``romsynth.routes.sector`` (the LMIs and their sector
forms, assembled and checked there with ``romsynth.core.exact``) and
``romsynth.routes.sos`` / ``romsynth.sos`` (the SOS identities).
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction
from typing import TYPE_CHECKING

import sympy as sp
from flint import fmpq, fmpq_mat

from romsynth.verify import claims
from romsynth.verify.rational import (
    block,
    diagonal,
    flint,
    fq,
    identity,
    parse_fraction,
    positive_definite,
    psd_exact,
    rational,
    rational_any,
)
from romsynth.verify.session import Session

if TYPE_CHECKING:
    from romsynth.verify.dynamics import Dynamics

__all__ = ["MARGIN_REL_TOL", "check_lmis", "check_sos", "polynomial_V", "quadratic_V"]

#: A recorded margin must be within this relative distance of verify's own estimate of the
#: best margin (the extreme eigenvalue): a margin shown is the margin, not a weaker number.
MARGIN_REL_TOL = 2e-3


def _margin_is_the_margin(
    ck: Session, key: str, S: fmpq_mat, claimed: Fraction, field: str | None = None
) -> None:
    """The claimed margin m of S >= m I is (to MARGIN_REL_TOL) the smallest eigenvalue of S.

    The exact check proves S - m I > 0, so m is at most the true margin; the floating-point
    eigenvalue shows it is not much less. The value shown is then the value proved."""
    import numpy as np

    values = np.linalg.eigvalsh(
        np.array([[float(S[i, j]) for j in range(S.ncols())] for i in range(S.nrows())])
    )
    best = float(values.min())
    scale = float(np.abs(values).max()) or 1.0
    ok = float(claimed) >= best * (1 - MARGIN_REL_TOL) - 1e-12 * scale
    ck.record(  # later checks do not depend on it: record, and go on
        f"{key}_margin",
        ok,
        f"the recorded margin {float(claimed):.6g} is the margin ({best:.6g}, to "
        f"{MARGIN_REL_TOL:g} relative)"
        if ok
        else f"the recorded margin {float(claimed):.6g} understates the margin {best:.6g} of "
        f"{key}: the number shown is not the number proved",
        field or f"conditions[{key}].margin",
    )
    if field is None:
        value = {"lyap1": "rho", "lyap2": "lambda"}[key]
        claims.compare_condition(ck, key, ck.constant(value), None)


def _require_positive_definite(ck: Session, P: fmpq_mat) -> None:
    """V = z'Pz >= 0 with Omega_beta bounded (Definition 1): P > 0, exactly (Sylvester)."""
    ok, index = positive_definite(P)
    ck.require(
        "P_positive_definite",
        ok,
        "P is symmetric positive definite (exact leading minors)"
        if ok
        else f"P is not positive definite: leading minor {index} is not positive",
        "matrices.P.exact",
    )


def _output_gap(P: fmpq_mat, C: fmpq_mat, rho: Fraction) -> fmpq_mat:
    """P - rho C'C, whose smallest eigenvalue is lyap1's margin."""
    return P - C.transpose() * C * fq(rho)


def _minors(ok: bool, index: int | None) -> str:
    return "(exact minors" + ("" if ok else f"; leading minor {index} is not positive") + ")"


# ----------------------------------------------------------------------- LMI routes
def check_lmis(ck: Session, dyn: Dynamics) -> fmpq_mat:
    """lyap2 then lyap1 for the certificate's exact P (LMI and local routes); returns P."""
    P_sym = ck.matrix("P")
    ck.require(
        "P_symmetric",
        P_sym == P_sym.T and P_sym.shape[0] == len(dyn.names),
        f"P is a symmetric {P_sym.shape[0]}x{P_sym.shape[1]} rational matrix",
    )
    P = flint(P_sym)
    _require_positive_definite(ck, P)
    lam, gamma, rho = ck.constant("lambda"), ck.constant("gamma"), ck.constant("rho")
    dyn, spread2, spread1 = _enclosed(dyn, P, rho)
    _recorded_spread(ck, "lyap2", spread2)
    _recorded_spread(ck, "lyap1", spread1)
    M, form = _lyap2_matrix(ck, dyn, P, lam, gamma)
    m2 = ck.margin("lyap2")
    worst = M * (-1) - identity(M.nrows()) * fq(spread2)  # every matrix of the enclosure
    ok, index = positive_definite(worst - identity(M.nrows()) * fq(m2))
    ck.require(
        "lyap2",
        ok,
        f"{form} <= -{float(m2):.3g} I with lambda = "
        f"{float(lam):.6g}, gamma = {float(gamma):.6g} {_minors(ok, index)}{_covered(spread2)}",
    )
    _margin_is_the_margin(ck, "lyap2", worst, m2)
    m1 = ck.margin("lyap1")
    gap = _output_gap(P, flint(dyn.C), rho) - identity(P.nrows()) * fq(spread1)
    ok, index = positive_definite(gap - identity(P.nrows()) * fq(m1))
    ck.require(
        "lyap1",
        ok,
        f"P - rho C'C >= {float(m1):.3g} I with rho = {float(rho):.6g} "
        f"{_minors(ok, index)}{_covered(spread1)}",
    )
    _margin_is_the_margin(ck, "lyap1", gap, m1)
    return P


def _recorded_spread(ck: Session, key: str, mine: Fraction) -> None:
    """The ``enclosure_spread`` a condition records (and its detail quotes) is there exactly
    when the check reads irrational entries, and covers at least verify's own (certify's
    enclosure is the coarser one)."""
    condition = ck.cert.condition(key)
    text = (condition.exact if condition else {}).get("enclosure_spread")
    recorded = None if text is None else parse_fraction(text, f"{key} enclosure_spread")
    ok = (recorded is None) == (mine == 0) and (recorded is None or recorded >= mine)
    ck.require(
        f"{key}_enclosure",
        ok,
        "no irrational entry: a plain exact check"
        if recorded is None and ok
        else f"the enclosure of the irrational entries ({float(mine):.1e} by verify's own) is "
        + ("accounted for" if ok else f"not what the certificate records ({text})"),
        f"conditions[{key}].exact.enclosure_spread",
    )


def _covered(spread: Fraction) -> str:
    if not spread:
        return ""
    return f", for every matrix within {float(spread):.1e} of the enclosed irrational entries"


def _enclosed(dyn: Dynamics, P: fmpq_mat, rho: Fraction) -> tuple[Dynamics, Fraction, Fraction]:
    """A, E, C at the rational midpoints of verify's own enclosures of their irrational
    entries (a gain sqrt(10)), and the spectral bounds of what the enclosure leaves out:
    for lyap2, the largest row sum of |A - A_mid|'|P| + |P||A - A_mid| beside |P||E - E_mid|
    (the symmetric radius of the LMI matrix); for lyap1, of rho |C'C - C_mid'C_mid|."""
    A, RA = _split(dyn.A)
    E, RE = _split(dyn.E)
    C, RC = _split(dyn.C)
    if not any(v for R in (RA, RE, RC) for row in R for v in row):
        return dyn, Fraction(0), Fraction(0)
    absP = [[abs(Fraction(int(P[i, j].p), int(P[i, j].q))) for j in range(P.ncols())]
            for i in range(P.nrows())]  # fmt: skip
    top = _plus(_times(_transpose(RA), absP), _times(absP, RA))
    PE = _times(absP, RE) if RE and RE[0] and not dyn.vanishes else [[] for _ in absP]
    rows = [sum(a) + sum(b) for a, b in zip(top, PE, strict=True)]
    rows += [sum(col) for col in zip(*PE, strict=True)] if PE and PE[0] else []
    absC = [[abs(Fraction(str(v))) for v in row] for row in C.tolist()]
    gap = _plus(_plus(_times(_transpose(absC), RC), _times(_transpose(RC), absC)),
                _times(_transpose(RC), RC))  # fmt: skip
    spread1 = rho * max((sum(row) for row in gap), default=Fraction(0))
    return dataclasses.replace(dyn, A=A, E=E, C=C), max(rows, default=Fraction(0)), spread1


def _split(m: sp.Matrix) -> tuple[sp.Matrix, list[list[Fraction]]]:
    """The rational midpoint of a constant matrix and its entrywise radius (0 if rational)."""
    from romsynth.verify.enclose import enclosing_interval

    mids, radii = [], []
    for row in m.tolist():
        pairs = [enclosing_interval(v, bits=512) for v in row]
        mids.append([sp.Rational(Fraction(lo + hi) / 2) for lo, hi in pairs])
        radii.append([(hi - lo) / 2 for lo, hi in pairs])
    return sp.Matrix(m.rows, m.cols, [v for row in mids for v in row]), radii


def _times(a: list[list[Fraction]], b: list[list[Fraction]]) -> list[list[Fraction]]:
    return [[sum((x * y for x, y in zip(row, col, strict=True)), Fraction(0))
             for col in zip(*b, strict=True)] for row in a]  # fmt: skip


def _plus(a: list[list[Fraction]], b: list[list[Fraction]]) -> list[list[Fraction]]:
    return [[x + y for x, y in zip(ra, rb, strict=True)] for ra, rb in zip(a, b, strict=True)]


def _transpose(a: list[list[Fraction]]) -> list[list[Fraction]]:
    return [list(col) for col in zip(*a, strict=True)]


def _lyap2_matrix(
    ck: Session, dyn: Dynamics, P: fmpq_mat, lam: Fraction, gamma: Fraction
) -> tuple[fmpq_mat, str]:
    """The matrix of eq. (lyap2) for the dynamics' form (sector, rows, vanishing w), and
    the form's text."""
    A = flint(dyn.A)
    top = A.transpose() * P + P * A + P * fq(lam)
    if dyn.rows is not None:
        M, taus = _row_sector_matrix(ck, dyn, P, top, gamma)
        form = (
            "[[A'P + PA + lambda P + Dz, P], [P, -diag(tau)]]"
            if M.nrows() == 2 * P.nrows()
            else "[[A'P + PA + lambda P + Dz, PE, P], [E'P, Dw - gamma I, 0], [P, 0, -diag(tau)]]"
        )
        shown = ", ".join(f"{float(t):.6g}" for t in taus)
        return M, f"the row-wise sector LMI {form} (tau = {shown})"
    form = "[[A'P + PA + lambda P, PE], [E'P, -gamma I]]"
    if dyn.sector:
        return _sector_matrix(ck, dyn, P, top, gamma), form
    if dyn.vanishes:
        return top, form
    PE = P * flint(dyn.E)
    return block(top, PE, PE.transpose(), identity(dyn.E.shape[1]) * (-fq(gamma))), form


def _with_multiplier_column(left: fmpq_mat, P: fmpq_mat, q: int, corner: fmpq_mat) -> fmpq_mat:
    """[[left, [P; 0]], [[P, 0], corner]]: the S-procedure's column of phi (q rows of w)."""
    p = P.nrows()
    column = fmpq_mat(
        [[P[i, j] for j in range(p)] for i in range(p)] + [[fmpq(0)] * p for _ in range(q)]
    )
    return block(left, column, column.transpose(), corner)


def _sector_matrix(ck: Session, dyn: Dynamics, P: fmpq_mat, top: fmpq_mat, gamma) -> fmpq_mat:
    """[[top + tau L^2 I, PE, P], [E'P, -gamma I, 0], [P, 0, -tau I]] (S-procedure form)."""
    condition = ck.cert.condition("lyap2")
    tau = parse_fraction((condition.exact if condition else {}).get("tau"), "tau")
    p = P.nrows()
    joint = dyn.sector_w is not None
    factor = 2 if joint else 1  # ||phi||^2 <= 2 L^2 ||z||^2 + 2 L_w^2 ||w||^2
    top = top + identity(p) * (fq(tau) * fq(dyn.sector) * fq(dyn.sector) * factor)
    corner = identity(p) * (-fq(tau))
    if joint:
        gamma = gamma - 2 * tau * dyn.sector_w * dyn.sector_w
    if dyn.vanishes or dyn.E.shape[1] == 0:
        return block(top, P, P, corner)
    PE = P * flint(dyn.E)
    q = dyn.E.shape[1]
    left = block(top, PE, PE.transpose(), identity(q) * (-fq(gamma)))
    return _with_multiplier_column(left, P, q, corner)


def _recorded_taus(ck: Session, p: int) -> list[Fraction]:
    """lyap2's exact multipliers ``taus``: one tau_i >= 0 per row of phi."""
    condition = ck.cert.condition("lyap2")
    text = (condition.exact if condition else {}).get("taus")
    parts = [t.strip() for t in text.split(",")] if isinstance(text, str) else []
    if len(parts) != p:
        ck.require(
            "sector_multipliers",
            False,
            f"the certificate records {len(parts)} exact multipliers tau_i for {p} rows of phi",
        )
    taus = [parse_fraction(t, "tau") for t in parts]
    negative = [i for i, t in enumerate(taus) if t < 0]
    ck.require(
        "sector_multipliers",
        not negative,
        f"{p} exact multipliers tau_i >= 0, one per row of phi (S-procedure)"
        if not negative
        else f"tau_{negative[0]} = {float(taus[negative[0]]):.6g} is negative",
    )
    return taus


def _row_sector_matrix(
    ck: Session, dyn: Dynamics, P: fmpq_mat, top: fmpq_mat, gamma: Fraction
) -> tuple[fmpq_mat, list[Fraction]]:
    """[[top + Dz, PE, P], [E'P, Dw - gamma I, 0], [P, 0, -diag(tau)]] (row-wise S-procedure).

    phi_i^2 <= (sum_j L_ij |z_j| + sum_k Lw_ik |w_k|)^2 <= m_i (sum_j L_ij^2 z_j^2 +
    sum_k Lw_ik^2 w_k^2) by Cauchy-Schwarz, m_i the number of non-zero entries of row i, so
    Dz = diag_j(sum_i tau_i m_i L_ij^2) and Dw = diag_k(sum_i tau_i m_i Lw_ik^2), built from
    the confirmed entries and the certificate's exact multipliers (lyap2's ``taus``).
    """
    Lz, Lw = dyn.rows
    p = P.nrows()
    taus = _recorded_taus(ck, p)
    weights = [sum(1 for v in Lz[i] + Lw[i] if v != 0) for i in range(p)]
    dz = [
        sum((taus[i] * weights[i] * Lz[i][j] ** 2 for i in range(p)), Fraction(0)) for j in range(p)
    ]
    top = top + diagonal(dz)
    corner = diagonal([-t for t in taus])
    q = 0 if dyn.vanishes else dyn.E.shape[1]
    if any(len(row) not in (0, q) for row in Lw):
        ck.require("sector_bound_w", False, f"Lw has columns for w but w has {q} components")
    if q == 0:
        return block(top, P, P, corner), taus
    dw = [
        sum((taus[i] * weights[i] * Lw[i][k] ** 2 for i in range(p) if Lw[i]), Fraction(0))
        for k in range(q)
    ]
    PE = P * flint(dyn.E)
    left = block(top, PE, PE.transpose(), diagonal([v - gamma for v in dw]))
    return _with_multiplier_column(left, P, q, corner), taus


# ------------------------------------------------------------------------ SOS route
def _gram_shape_ok(basis, rows, n: int) -> bool:
    return (
        isinstance(basis, list)
        and isinstance(rows, list)
        and len(rows) == len(basis)
        and all(isinstance(m, list) and len(m) == n for m in basis)
        and all(isinstance(e, int) and 0 <= e <= 64 for m in basis for e in m)
        and all(isinstance(row, list) and len(row) == len(basis) for row in rows)
    )


def _gram_poly(ck: Session, record: dict, variables, name: str) -> tuple[sp.Poly, fmpq_mat]:
    """m'Gm for a recorded Gram certificate, and G (exact), after shape checks."""
    basis, rows = record.get("basis"), record.get("exact")
    where = f"matrices.sos.{name}".replace("sos.s_", "sos.multipliers.")
    ok = _gram_shape_ok(basis, rows, len(variables))
    ck.require(f"gram_{name}", ok, f"the Gram certificate of {name} is well formed", where)
    G = [[parse_fraction(v, f"{name} Gram") for v in row] for row in rows]
    symmetric = all(G[i][j] == G[j][i] for i in range(len(G)) for j in range(len(G)))
    ck.require(
        f"gram_{name}", symmetric, f"the Gram matrix of {name} is symmetric", f"{where}.exact"
    )
    G_exact = flint(sp.Matrix(G).applyfunc(rational_any))
    margin = parse_fraction(record.get("margin", "0"), f"{name} Gram margin")
    path = f"{where}.margin"
    ck.require(
        f"gram_{name}",
        margin >= 0 and psd_exact(G_exact - identity(len(G)) * fq(margin)),
        f"the Gram matrix of {name} is >= {float(margin):.3g} I (exact)",
        path,
    )
    _margin_is_the_margin(ck, f"gram_{name}", G_exact, margin, path)
    m = [sp.Mul(*[v**e for v, e in zip(variables, mono, strict=True)]) for mono in basis]
    expr = sum(
        (rational(G[i][j]) * m[i] * m[j] for i in range(len(m)) for j in range(len(m))),
        sp.Integer(0),
    )
    return sp.Poly(expr, *variables, domain=sp.QQ), G_exact


def check_sos(ck: Session, dyn: Dynamics) -> fmpq_mat:
    """SOS route: both polynomial identities with their Gram certificates, exactly."""
    z = list(dyn.symbols)
    P_sym = ck.matrix("P")
    ck.require("P_symmetric", P_sym == P_sym.T and P_sym.shape[0] == len(z), "P_low is symmetric")
    V = ck.polynomial(z)
    sos = ck.records["matrices"].get("sos") or {}
    lam, gamma, rho = ck.constant("lambda"), ck.constant("gamma"), ck.constant("rho")
    P = _sos_lyap1(ck, dyn, V, P_sym, sos, rho)
    _sos_lyap2(ck, dyn, V, sos, lam, gamma)
    return P


def _sos_lyap1(ck: Session, dyn: Dynamics, V: sp.Poly, P_sym, sos: dict, rho) -> fmpq_mat:
    """V - z'Pz = m'Gm with G PSD, and P - rho C'C >= margin I (exact); returns P."""
    z = list(dyn.symbols)
    zPz = sp.Poly((sp.Matrix(z).T * P_sym * sp.Matrix(z))[0, 0], *z, domain=sp.QQ)
    g1, G1 = _gram_poly(ck, sos.get("lyap1") or {}, z, "lyap1")
    ok1 = (V - zPz - g1).is_zero and psd_exact(G1)
    m1 = ck.margin("lyap1")
    P = flint(P_sym)
    _require_positive_definite(ck, P)
    gap = _output_gap(P, flint(dyn.C), rho)
    _margin_is_the_margin(ck, "lyap1", gap, m1)
    ok_m, _ = positive_definite(gap - identity(len(z)) * fq(m1))
    ck.require(
        "lyap1",
        ok1 and ok_m,
        "V - z'Pz = m'Gm with G PSD and P - rho C'C >= margin I (exact)"
        if ok1 and ok_m
        else "lyap1 does not hold exactly for the recorded V, P and Gram matrix",
    )
    return P


def _sos_lyap2(ck: Session, dyn: Dynamics, V: sp.Poly, sos: dict, lam, gamma) -> None:
    """-grad V . (f + E w) - lambda V + gamma ||w||^2 - sum s_i (b_i^2 - z_i^2) = m'Gm."""
    z = list(dyn.symbols)
    n = len(z)
    q = 0 if dyn.vanishes else dyn.E.shape[1]
    w = [sp.Symbol(f"_w{j}", real=True) for j in range(q)]
    zw = z + w
    flow = dyn.A * sp.Matrix(z) + dyn.phi + (dyn.E * sp.Matrix(w) if q else sp.zeros(n, 1))
    Ve = V.as_expr()
    p2 = -sum((sp.diff(Ve, z[k]) * flow[k] for k in range(n)), sp.Integer(0))
    p2 += -rational(lam) * Ve + rational(gamma) * sum((wj**2 for wj in w), sp.Integer(0))
    ok_s = True
    for key, record in (sos.get("multipliers") or {}).items():
        k = int(key)
        bound = dyn.bounds[k] if 0 <= k < n else None
        if bound is None:
            ck.require("multipliers", False, f"a multiplier for the unbounded coordinate {k}")
        s_k, G_k = _gram_poly(ck, record, zw, f"s_{k}")
        ok_s = ok_s and psd_exact(G_k)
        p2 -= s_k.as_expr() * (sp.Rational(bound) ** 2 - z[k] ** 2)
    g2, G2 = _gram_poly(ck, sos.get("lyap2") or {}, zw, "lyap2")
    m2 = ck.margin("lyap2")
    _margin_is_the_margin(ck, "lyap2", G2, m2)
    shifted = G2 - identity(G2.nrows()) * fq(m2)
    ok2 = ok_s and (sp.Poly(sp.expand(p2), *zw, domain=sp.QQ) - g2).is_zero and psd_exact(shifted)
    ck.require(
        "lyap2",
        ok2,
        f"-grad V . (f + E w) - lambda V + gamma ||w||^2 - sum s_i (b_i^2 - z_i^2) = m'Gm, G "
        f"and every s_i's Gram PSD (exact; lambda = {float(lam):.6g}, gamma = "
        f"{float(gamma):.6g})"
        if ok2
        else "lyap2 does not hold exactly for the recorded V, gamma, multipliers and Gram",
    )


# ----------------------------------------------------------------- V at a point
def quadratic_V(ck: Session, dyn: Dynamics, P: fmpq_mat, z: sp.Matrix) -> sp.Expr:
    """V(z) = z'Pz with the certificate's exact P (the LMI and local routes)."""
    P_sym = sp.Matrix(
        [
            [sp.Rational(int(P[i, j].p), int(P[i, j].q)) for j in range(P.ncols())]
            for i in range(P.nrows())
        ]
    )
    return (z.T * P_sym * z)[0, 0]


def polynomial_V(ck: Session, dyn: Dynamics, P: fmpq_mat, z: sp.Matrix) -> sp.Expr:
    """V(z) from the recorded monomials and exact coefficients (the SOS route)."""
    at = dict(zip(dyn.symbols, z, strict=True))
    return ck.polynomial(dyn.symbols).as_expr().subs(at, simultaneous=True)

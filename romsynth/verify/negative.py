"""A not-certified certificate: what its negative verdict rests on, re-established.

Claims re-checked:

- ``negative_verdict``: the certificate names the conditions that fail;
- ``negative_scope``: a refusal before the error dynamics leaves nothing more to re-check;
- otherwise its error dynamics are recomputed and compared (``romsynth.verify.dynamics``),
  and ``decay_above_alpha`` (eq. (gain-conditions)): a failed gain precondition, the loop
  decays no faster than alpha, is decided exactly by the Hurwitz determinants of
  A + (alpha/2) I;
- ``negative_unproved``: failures that rest on an infeasible SDP, a bound or a fixed point
  that does not close cannot be re-proved without a solver: they are named, not confirmed.

Mirrors the ``decay_above_alpha`` precondition of ``romsynth.routes.lmi`` (``max_decay``,
eigenvalues in floating point there; exact Routh-Hurwitz determinants here).
"""

from __future__ import annotations

import sympy as sp

from romsynth.model.symbolic import derive_model
from romsynth.spec.build import load_problem_bytes
from romsynth.verify.dynamics import check_matrices
from romsynth.verify.problem import with_interface
from romsynth.verify.session import Session

__all__ = ["is_hurwitz", "run_negative"]


def run_negative(ck: Session) -> None:
    """Re-establish a negative verdict as far as it can be without a solver."""
    ck.negative = True
    failing = [c for c in ck.cert.conditions if not c.holds]
    ck.require(
        "negative_verdict",
        bool(failing),
        "the certificate claims no guarantee; it names the failing conditions: "
        + (", ".join(c.key for c in failing) or "none (inconsistent)"),
    )
    keys = {c.key for c in failing}
    if "linear_error_dynamics" in keys or "route" in keys or not ck.records["matrices"].get("A"):
        ck.record(
            "negative_scope",
            True,
            "the verdict rests on a refusal before the error dynamics; nothing more to re-check",
        )
        return
    problem = with_interface(ck, load_problem_bytes(ck.raw, ck.problem_path))
    dyn = check_matrices(ck, derive_model(problem), bound_sector=False)
    if "decay_above_alpha" in keys:
        _confirm_no_decay(ck, dyn.A, sp.sympify(problem.safety.alpha))
    rest = sorted(keys - {"decay_above_alpha"})
    if rest:
        ck.record(
            "negative_unproved",
            True,
            "not re-provable without a solver (an infeasible SDP, a bound or a fixed point "
            f"that does not close): {', '.join(rest)}",
        )


def _confirm_no_decay(ck: Session, A: sp.Matrix, alpha: sp.Expr) -> None:
    """No lambda > alpha exists: A + (alpha/2) I is not Hurwitz (exactly; alpha may be an
    exact irrational such as sqrt(2))."""
    shift = alpha / 2 * sp.eye(A.shape[0])
    hurwitz = is_hurwitz(A + shift)
    ck.require(
        "decay_above_alpha",
        not hurwitz,
        "confirmed exactly: A + (alpha/2) I is not Hurwitz (its Hurwitz determinants are "
        "not all positive), so no lambda > alpha exists"
        if not hurwitz
        else "NOT confirmed: A + (alpha/2) I is Hurwitz, a decay above alpha exists",
    )


def is_hurwitz(M: sp.Matrix) -> bool:
    """All roots in the open left half plane: Routh-Hurwitz on the exact characteristic
    polynomial (leading coefficient 1, every Hurwitz determinant > 0)."""
    lam = sp.Symbol("_s")
    coeffs = [sp.nsimplify(c) for c in sp.Poly(M.charpoly(lam).as_expr(), lam).all_coeffs()]
    n = len(coeffs) - 1
    a = coeffs  # a[0] s^n + a[1] s^(n-1) + ... + a[n]
    if any(c <= 0 for c in a):
        return False
    H = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            k = 2 * (j + 1) - (i + 1)
            if 0 <= k <= n:
                H[i, j] = a[k]
    return all(H[:k, :k].det() > 0 for k in range(1, n + 1))

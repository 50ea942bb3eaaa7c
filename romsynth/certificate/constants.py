"""The registry of the certificate's constants: one entry per name a certificate may state.

Every module that writes, reads, checks or shows a constant takes its name from here
(certify's records, the reader's schema, verify's sign and twin checks, the report's
tables), so a name no module owns cannot appear. Each entry gives the paper's symbol,
what it is, its sign (Theorem 2 and Definition 1 hold only for the signs stated), and
the condition of the certificate that establishes or uses it (the report shows that
condition's margin beside the constant).

The code name of a symbol can differ from the certificate's (``lambda`` is ``decay`` in
code: ``lambda`` is a Python keyword); docs/naming.md has the whole contract.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

__all__ = [
    "CONSTANTS",
    "INFIMA",
    "NAMES",
    "WEAK_FRACTION",
    "DEPTH_GAP",
    "depth_upper_allowed",
    "NON_NEGATIVE",
    "POSITIVE",
    "Constant",
    "constant_named",
]


@dataclass(frozen=True)
class Constant:
    """One constant a certificate may state."""

    name: str  # as the certificate stores it
    symbol: str  # the paper's symbol, plain text
    latex: str  # the paper's symbol, LaTeX
    meaning: str
    sign: str  # "positive", "non-negative" or "any"
    condition: str | None = None  # the condition that establishes or uses it
    infimum: bool = False  # a sound lower bound of an infimum (its sampled value lies above)


#: Every constant, in the order certify records them on the LMI route.
CONSTANTS: tuple[Constant, ...] = (
    Constant("lambda_sup", "-2 max Re eig A", r"\bar\lambda",
             "supremum of the decay rates of V = z'Pz: the lambda sweep's upper end", "any",
             "lyap2"),
    Constant("L", "L", "L", "sector bound ||phi|| <= L ||z||", "non-negative", "sector_bound"),
    Constant("L_w", "L_w", "L_w", "sector bound of phi in w", "non-negative", "sector_bound"),
    Constant(
        "L_rows_max", "max L_ij", r"\max L_{ij}", "largest row-wise sector entry",
        "non-negative", "sector_bound",
    ),
    Constant("delta", "delta", r"\delta", "sup ||d|| over the region", "non-negative",
             "bound_delta"),
    Constant("A0", "A0", "A_0", "sup ||J_kappa (f + g kappa)||", "non-negative", "bound_A0"),
    Constant("A1", "A1", "A_1", "sup ||J_kappa g||_2", "non-negative", "bound_A1"),
    Constant("A2", "A2", "A_2", "sup ||J_kappa||_2", "non-negative", "bound_A2"),
    Constant(
        "issf_separation", "inf max(|L_g h|^2, -b)", r"\inf \max(\|L_g h\|^2, -b)",
        "ISSf separation over the region", "any", "issf", infimum=True,
    ),
    Constant("beta_cap", "beta_cap", r"\bar\beta", "level over which delta was bounded",
             "non-negative", "beta_within_cap"),
    Constant("cbar", "cbar", r"\bar c", "the region Y_cbar of every bound", "non-negative",
             "region_closure"),
    Constant("rho", "rho", r"\rho", "V >= rho ||psi - kappa||^2", "positive", "lyap1"),
    Constant("lambda", "lambda", r"\lambda", "decay rate of V", "positive", "lyap2"),
    Constant("gamma", "gamma", r"\gamma", "gain of w in the decay inequality", "non-negative",
             "lyap2"),
    Constant("alpha", "alpha", r"\alpha", "class-K rate of the safety filter", "positive",
             "gain_condition"),
    Constant("epsilon", "epsilon", r"\varepsilon", "ISSf gain", "positive", "gain_condition"),
    Constant("sigma", "sigma", r"\sigma", "robustness gain of the filter", "positive"),
    Constant("wbar", "wbar", r"\bar w", "sup ||w|| over Omega_beta", "non-negative",
             "beta_fixed_point"),
    Constant("iota", "iota", r"\iota", "gamma wbar^2", "non-negative", "beta_fixed_point"),
    Constant("beta", "beta", r"\beta", "level of Omega_beta", "positive", "beta_fixed_point"),
    Constant("mu", "mu", r"\mu", "weight of V in B = h - V / mu", "positive", "gain_condition"),
    Constant("c", "c", "c", "inflation of the safe set", "non-negative", "region_closure"),
    Constant("alpha_max", "alpha_max", r"\alpha_{\max}", "largest alpha for this V and mu",
             "any", "gain_condition"),
)  # fmt: skip

#: The strength threshold: a certificate is weak when c is at least this fraction of the
#: depth of some constraint over Y (romsynth.theorem.scope).
WEAK_FRACTION = Fraction(1, 2)

#: The depth bracket's width: a certificate states ``depth_upper`` only when it is within
#: ``depth_lower + DEPTH_GAP (|depth_lower| + 1e-3)`` (else ``null``), so the upper end is a
#: checked claim of tightness, not any true number above the depth.
DEPTH_GAP = Fraction(1, 1000)


def depth_upper_allowed(lower: Fraction, upper: Fraction) -> bool:
    """Whether ``upper`` is close enough to ``lower`` to be stated (:data:`DEPTH_GAP`)."""
    return upper <= lower + DEPTH_GAP * (abs(lower) + Fraction(1, 1000))

#: Every name, in the registry's order.
NAMES: tuple[str, ...] = tuple(c.name for c in CONSTANTS)
_BY_NAME = {c.name: c for c in CONSTANTS}
POSITIVE: frozenset[str] = frozenset(c.name for c in CONSTANTS if c.sign == "positive")
NON_NEGATIVE: frozenset[str] = frozenset(c.name for c in CONSTANTS if c.sign == "non-negative")
INFIMA: frozenset[str] = frozenset(c.name for c in CONSTANTS if c.infimum)

assert len(_BY_NAME) == len(CONSTANTS), "a constant is registered twice"


def constant_named(name: str) -> Constant:
    """The registry entry of ``name`` (KeyError naming the known ones otherwise)."""
    try:
        return _BY_NAME[name]
    except KeyError:
        known = ", ".join(NAMES)
        raise KeyError(f"{name!r} is not a certificate constant (known: {known})") from None

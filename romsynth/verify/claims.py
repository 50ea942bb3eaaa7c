"""What a reader sees, re-established: exact twins, the hypotheses, the sentences.

Three classes of claim that the proofs of the other claim groups (``dynamics``, ``lmis``,
``theorem``, ``bounds``, ...) do not cover by themselves:

- **Twins** (``exact_twin``, ``exact_twins``). A certificate shows doubles and proves
  exact rationals. Every double with an exact twin must be the nearest double of it
  (Python's ``float(Fraction)`` is correctly rounded), every copy of a constant inside a
  condition must equal the constant, and a condition's ``value`` and ``margin`` must carry
  their twins; a condition's value and margin are the rebuilt ones
  (:func:`compare_condition`, ``<key>_value``, ``<key>_margin``).
- **Hypotheses** (``status``, ``summary``, ``conditions_known``, ``labels``,
  ``conditions_complete``, ``constants_known``, ``hypothesis_*``, ``declared_gains``,
  ``sigma_allowed``, ``hypotheses``). Theorem 2 and Definition 1 hold only for alpha,
  epsilon, mu, rho, lambda > 0, sigma > 0 (or omitted with delta = 0 proved, eq.
  (issf-rom)), iota, c, gamma >= 0; the gains must be the problem's; a condition must
  carry the label of the method that establishes it, and every condition must be one this
  checker knows.
- **Sentences** (``inflation``, ``guarantee``, ``scope``, ``notes``, ``prose_numbers``).
  The status, its summary, the guarantee, the scope and the notes are rebuilt from the
  exact values verify re-established (``romsynth.certificate.explain``) and must be the
  certificate's, word for word; every number quoted in prose is a number checked.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction

import sympy as sp

from romsynth.certificate import explain
from romsynth.certificate.records import PROOF_LABELS, status_of, status_sentence
from romsynth.verify.rational import fraction_or_none as _fraction

__all__ = [
    "KNOWN_CONSTANTS",
    "check_twins",
    "check_status",
    "check_hypotheses",
    "check_labels",
    "check_sentences",
    "compare_condition",
    "check_prose",
]

#: Constants verify re-establishes (any other name in a certified certificate fails).
KNOWN_CONSTANTS = frozenset(
    {
        "delta", "issf_separation", "cbar", "rho", "lambda", "gamma", "alpha", "epsilon",
        "sigma", "wbar", "iota", "beta", "mu", "c", "alpha_max", "A0", "A1", "A2",
        "beta_cap", "L", "L_w", "L_rows_max", "lambda_sup",
    }
)  # fmt: skip

#: Constants that are sound lower bounds of an infimum (their sampled value lies above).
_INFIMA = frozenset({"issf_separation"})

_POSITIVE = ("alpha", "epsilon", "lambda", "mu", "rho", "beta", "sigma")
_NON_NEGATIVE = (
    "gamma", "iota", "c", "wbar", "delta", "cbar", "A0", "A1", "A2", "L", "L_w",
    "L_rows_max", "beta_cap",
)  # fmt: skip

#: The labels a condition may carry, by key: the method that establishes it.
_LABELS = {
    "route": {"symbolic"},
    "smooth_filter": {"symbolic"},
    "sigma_allowed": {"symbolic"},
    "linear_error_dynamics": {"symbolic"},
    "interface_synthesis": {"symbolic"},
    "chart_invariant": {"symbolic"},
    "issf": {"interval"},
    "bound_delta": {"symbolic", "interval"},
    "bound_A0": {"interval"},
    "bound_A1": {"interval"},
    "bound_A2": {"interval"},
    "sector_bound": {"interval", "symbolic"},
    "sector_bound_w": {"interval", "symbolic"},
    "lyap1": {"sdp+check"},
    "lyap2": {"sdp+check"},
    "beta_fixed_point": {"interval", "sdp+check", "symbolic"},
    "gain_condition": {"symbolic"},
    "region_closure": {"interval", "sdp+check", "symbolic"},
    "start_in_W": {"interval"},
    "omega_in_domain": {"symbolic"},
    "beta_within_cap": {"symbolic"},
    "w_in_box": {"interval"},
    "workspace_invariance": {"interval"},
}

#: Conditions every certified certificate of a route must hold.
_REQUIRED = (
    "route", "smooth_filter", "linear_error_dynamics", "issf", "bound_delta",
    "lyap1", "lyap2", "beta_fixed_point", "gain_condition", "region_closure", "start_in_W",
    "omega_in_domain",
)  # fmt: skip

#: Entries of a condition's ``exact`` that copy a constant: (condition, entry) -> constant.
_COPIES = {
    ("lyap2", "lambda"): "lambda",
    ("lyap2", "gamma"): "gamma",
    ("lyap2", "L"): "L",
    ("lyap2", "L_w"): "L_w",
    ("lyap1", "rho"): "rho",
    ("beta_within_cap", "beta"): "beta",
    ("beta_within_cap", "beta_cap"): "beta_cap",
    ("bound_delta", "beta_cap"): "beta_cap",
    ("bound_delta", "delta"): "delta",
}


def _twin_of(value: float | None, text: object, path: str) -> str | None:
    """None when ``value`` is the nearest double of the exact ``text``, else the problem."""
    exact = _fraction(text)
    if exact is None:
        return _constant_twin(value, text, path)
    if value is None:
        return f"{path}: the exact twin {text} has no double beside it"
    if float(exact) != value:
        return (
            f"{path}: the double {value!r} is not the nearest double of its exact twin "
            f"{text} (= {float(exact)!r})"
        )
    return None


def _constant_twin(value: float | None, text: object, path: str) -> str | None:
    """An irrational exact twin (``-sqrt(10)``): ``value`` must be a double next to it."""
    from romsynth.spec.expressions import ExpressionError, exact_constant
    from romsynth.verify.enclose import enclosing_interval

    try:
        lo, hi = enclosing_interval(exact_constant(text), bits=512)
    except (ExpressionError, ValueError, TypeError):
        return f"{path}: the exact twin {text!r} is neither a rational nor an exact constant"
    if value is None:
        return f"{path}: the exact twin {text} has no double beside it"
    if value not in (float(lo), float(hi)):
        return (
            f"{path}: the double {value!r} is not the nearest double of its exact twin "
            f"{text} (in [{float(lo)!r}, {float(hi)!r}])"
        )
    return None


def _constant_twins(cert, certified: bool) -> list[tuple[str, str]]:
    bad = []
    for q in cert.constants:
        path = f"constants[{q.name}]"
        if q.value is None and q.exact is None:
            if certified:
                bad.append((f"{path}.value", f"{path}: no value in a certified certificate"))
            continue
        if q.exact is None:
            if certified or q.label in PROOF_LABELS:
                bad.append((f"{path}.exact", f"{path}: {q.value!r} has no exact twin"))
            continue
        problem = _twin_of(q.value, q.exact, f"{path}.value")
        if problem:
            bad.append((f"{path}.value", problem))
            continue
        if q.lower is not None and q.value is not None:
            # a sampled value lies on the far side of the sound bound it stands beside
            infimum = q.name in _INFIMA
            beyond = (
                q.lower < q.value - 1e-12 * abs(q.value)
                if infimum
                else (q.lower > q.value + 1e-12 * abs(q.value))
            )
            if beyond:
                side = "below the sound lower bound" if infimum else "above the sound bound"
                bad.append(
                    (
                        f"{path}.lower",
                        f"{path}: the sampled value {q.lower!r} is {side} {q.value!r}",
                    )
                )
        if q.ratio is not None:
            # the tightness of a bound: sound / sampled for a sup, sampled / sound for an inf
            ok = q.lower not in (None, 0) and q.value not in (None, 0)
            if ok:
                want = q.lower / q.value if q.name in _INFIMA else q.value / q.lower
                ok = abs(q.ratio - want) <= 1e-9 * abs(want)
            if not ok:
                bad.append((f"{path}.ratio", f"{path}: ratio {q.ratio!r} is not the tightness"))
    return bad


def _matrix_twins(matrices: dict) -> list[tuple[str, str]]:
    bad = []
    for name, record in matrices.items():
        if not isinstance(record, dict) or "rows" not in record:
            continue
        rows, exact = record.get("rows"), record.get("exact")
        path = f"matrices.{name}"
        if not isinstance(rows, list) or not isinstance(exact, list) or len(rows) != len(exact):
            bad.append((f"{path}.rows", f"{path}: rows and exact differ in shape"))
            continue
        for i, (row, twin) in enumerate(zip(rows, exact, strict=True)):
            if isinstance(row, list) != isinstance(twin, list):
                bad.append((f"{path}.rows[{i}]", f"{path}: row {i} differs in shape"))
                continue
            pairs = zip(row, twin, strict=False) if isinstance(row, list) else [(row, twin)]
            if isinstance(row, list) and len(row) != len(twin):
                bad.append((f"{path}.rows[{i}]", f"{path}: row {i} differs in length"))
                continue
            for j, (v, t) in enumerate(pairs):
                where = f"{path}.rows[{i}][{j}]" if isinstance(row, list) else f"{path}.rows[{i}]"
                problem = _twin_of(v, t, where)
                if problem:
                    bad.append((where, problem))
    return bad


def _condition_twins(cert, certified: bool) -> list[tuple[str, str]]:
    bad = []
    constants = {q.name: q for q in cert.constants}
    for c in cert.conditions:
        path = f"conditions[{c.key}]"
        for name, value in (("value", c.value), ("margin", c.margin)):
            if value is None:
                if name in c.exact:
                    bad.append((f"{path}.{name}", f"{path}.{name}: an exact twin with no value"))
                continue
            if name not in c.exact:
                if certified:
                    bad.append((f"{path}.exact.{name}", f"{path}.{name}: no exact twin"))
                continue
            problem = _twin_of(value, c.exact[name], f"{path}.{name}")
            if problem:
                bad.append((f"{path}.{name}", problem))
        for entry, text in c.exact.items():
            if entry in ("value", "margin", "taus"):
                continue
            if _fraction(text) is None:
                bad.append((f"{path}.exact.{entry}", f"{path}.exact.{entry}: not a rational"))
                continue
            copy = _COPIES.get((c.key, entry))
            q = constants.get(copy) if copy else None
            if copy and (q is None or q.exact is None or _fraction(q.exact) != _fraction(text)):
                bad.append(
                    (
                        f"{path}.exact.{entry}",
                        f"{path}.exact.{entry} = {text} differs from constant {copy} "
                        f"({None if q is None else q.exact})",
                    )
                )
    return bad


def check_twins(ck) -> None:
    """Every double beside an exact value is its nearest double; copies agree."""
    certified = ck.cert.status == "certified"
    bad = _constant_twins(ck.cert, certified)
    bad += _matrix_twins(ck.records["matrices"])
    bad += _condition_twins(ck.cert, certified)
    for path, problem in bad:
        ck.record("exact_twin", False, problem, path)
    if bad:
        ck.require("exact_twins", False, f"{len(bad)} number(s) shown differ from what was proved")
    ck.record(
        "exact_twins",
        True,
        "every double shown is the nearest double of its exact twin, and every copy of a "
        "constant equals it",
    )


def check_status(ck) -> None:
    """The status is the weakest label of the conditions; the summary is its sentence."""
    cert = ck.cert
    if cert.status == "refuted":  # validation found a violation: nothing is claimed
        ck.require(
            "status",
            False,
            "the certificate is refuted by its own validation (a simulated run violated the "
            "guarantee): it claims nothing, and nothing is verified",
            "status",
        )
    rebuilt = status_of(cert.conditions)
    if rebuilt != cert.status:
        ck.require(
            "status",
            False,
            f"the status '{cert.status}' is not what the conditions give ('{rebuilt}': the "
            "weakest label, or a failing condition)",
            "status",
        )
    if rebuilt != "certified":  # a certified summary quotes the strength: checked after it
        check_summary(ck)


def check_summary(ck) -> None:
    """The summary is the status sentence rebuilt from the conditions, the route, the
    strength record (verified before it, on a certified certificate) and the validation."""
    cert = ck.cert
    rebuilt = status_of(cert.conditions)
    sentence = status_sentence(rebuilt, cert.conditions, cert.route, cert.strength, cert.validation)
    ck.require(
        "summary",
        cert.summary == sentence,
        "the summary is the status sentence rebuilt from the conditions"
        if cert.summary == sentence
        else f"the summary differs from the rebuilt sentence: {sentence!r}",
        "summary",
    )


def check_labels(ck) -> None:
    """Every condition is known, carries its method's label, and the required ones exist."""
    cert = ck.cert
    keys = [c.key for c in cert.conditions]
    for c in cert.conditions:
        allowed = _LABELS.get(c.key)
        if allowed is None:
            ck.require(
                "conditions_known",
                False,
                f"condition '{c.key}' is not one this checker re-establishes",
                f"conditions[{c.key}]",
            )
        if c.label not in allowed:
            ck.require(
                "labels",
                False,
                f"condition '{c.key}' claims the label '{c.label}'; it is established by "
                f"{' or '.join(sorted(allowed))}",
                f"conditions[{c.key}].label",
            )
    dupes = sorted({k for k in keys if keys.count(k) > 1})
    missing = [k for k in _REQUIRED if k not in keys]
    missing += [k for k in ck.proof.requires if k not in keys]  # e.g. the local sector
    ck.require(
        "conditions_complete",
        not missing and not dupes,
        "every condition of Theorem 2 is present once, with its method's label"
        if not missing and not dupes
        else f"missing: {missing}; repeated: {dupes}",
        "conditions",
    )


def check_hypotheses(ck, problem, d_is_zero: bool) -> dict[str, Fraction]:
    """The signs Theorem 2 needs, the declared gains, sigma omitted only when d = 0."""
    cert = ck.cert
    unknown = [q.name for q in cert.constants if q.name not in KNOWN_CONSTANTS]
    ck.require(
        "constants_known",
        not unknown,
        "every constant is one this checker re-establishes"
        if not unknown
        else f"constants this checker does not re-establish: {unknown}",
        f"constants[{unknown[0]}]" if unknown else "constants",
    )
    values = {q.name: _lower_end(q.exact) for q in cert.constants if q.exact is not None}
    _check_signs(ck, values)
    _check_declared_gains(ck, problem.safety, cert)
    _check_delta_label(ck, d_is_zero)
    s = problem.safety
    ck.require(
        "sigma_allowed",
        s.sigma is not None or d_is_zero,
        "sigma declared"
        if s.sigma is not None
        else "sigma omitted: d = 0 proved (re-derived), "
        "and the filter built from the problem then has no 1/sigma term",
        "conditions[sigma_allowed]",
    )
    ck.record(
        "hypotheses",
        True,
        "alpha, epsilon, lambda, mu, rho, beta > 0; gamma, iota, c, wbar and every bound "
        ">= 0; the gains are the problem's",
    )
    return values


def _check_signs(ck, values: dict[str, Fraction]) -> None:
    """alpha, epsilon, lambda, mu, rho, beta, sigma > 0; the other constants >= 0."""
    for name in _POSITIVE:
        if name in values and not values[name] > 0:
            ck.require(
                f"hypothesis_{name}",
                False,
                f"{name} = {float(values[name]):.6g} must be > 0 (Definition 1, Theorem 2)",
                f"constants[{name}]",
            )
    for name in _NON_NEGATIVE:
        if name in values and values[name] < 0:
            ck.require(
                f"hypothesis_{name}",
                False,
                f"{name} = {float(values[name]):.6g} must be >= 0 (Definition 1, Theorem 2)",
                f"constants[{name}]",
            )


def _lower_end(text: str) -> Fraction:
    """An exact constant's value (a rational) or, for an irrational one (``sqrt(2)``), the
    lower end of verify's enclosure: enough for the sign checks, which it is used for."""
    value = _fraction(text)
    if value is not None:
        return value
    from romsynth.spec.expressions import exact_constant
    from romsynth.verify.enclose import enclosing_interval

    return enclosing_interval(exact_constant(text), bits=512)[0]


def _check_declared_gains(ck, s, cert) -> None:
    """alpha, epsilon (and sigma when declared) are the problem's, exactly (an irrational
    gain as the same exact constant: sqrt(2) is sqrt(2))."""
    from romsynth.spec.expressions import ExpressionError, exact_constant

    declared = {"alpha": s.alpha, "epsilon": s.epsilon}
    if s.sigma is not None:
        declared["sigma"] = s.sigma
    for name, value in declared.items():
        q = cert.constant(name)
        try:
            same = q is not None and sp.simplify(exact_constant(q.exact) - value) == 0
        except (ExpressionError, TypeError):
            same = False
        if not same:
            ck.require(
                "declared_gains",
                False,
                f"{name} = {None if q is None else q.exact} in the certificate, {value} in the "
                "problem",
                f"constants[{name}]",
            )
    if s.sigma is None and cert.constant("sigma") is not None:
        ck.require(
            "declared_gains", False, "the certificate has a sigma the problem does not declare",
            "constants[sigma]",
        )  # fmt: skip


def _check_delta_label(ck, d_is_zero: bool) -> None:
    """bound_delta is ``symbolic`` exactly when d = 0 is proved, else ``interval``."""
    delta = ck.cert.condition("bound_delta")
    if delta is not None and delta.label != ("symbolic" if d_is_zero else "interval"):
        ck.require(
            "labels",
            False,
            f"bound_delta claims the label '{delta.label}'; "
            + ("d = 0 is proved symbolically" if d_is_zero else "d is not zero: delta is an "
               "interval bound"),
            "conditions[bound_delta].label",
        )  # fmt: skip


def compare_condition(
    ck, key: str, value: Fraction | None, margin: Fraction | None, formula: str = ""
) -> None:
    """The condition's exact value and margin are the ones verify rebuilt (``formula``
    names what they are made of, for the message)."""
    condition = ck.cert.condition(key)
    if condition is None:
        return
    for name, rebuilt in (("value", value), ("margin", margin)):
        if rebuilt is None:
            continue
        claimed = _fraction(condition.exact.get(name))
        if isinstance(rebuilt, tuple):  # [low, high]: a formula of an irrational gain
            if claimed is not None and rebuilt[0] <= claimed <= rebuilt[1]:
                continue
            rebuilt = rebuilt[1]
        if claimed != rebuilt:
            ck.require(
                f"{key}_{name}",
                False,
                f"the {name} of '{key}' is {_short(condition.exact.get(name))}; rebuilt from the "
                f"exact values{f' ({formula})' if formula else ''} it is {_short(rebuilt)} "
                f"({float(rebuilt):.6g})",
                f"conditions[{key}].{name}",
            )


def _short(value) -> str:
    text = str(value)
    return text if len(text) <= 40 else text[:37] + "..."


def check_sentences(ck, problem, undercut, c: Fraction) -> None:
    """The guarantee and the notes are the sentences of the rebuilt c (the scope:
    :mod:`romsynth.verify.scope`)."""
    cert = ck.cert
    if c < 0:
        ck.require("inflation", False, f"the rebuilt inflation c = {float(c):.6g} is negative")
    pairs = (
        ("guarantee", cert.guarantee, explain.guarantee_sentence(c)),
        ("notes", list(cert.notes), list(explain.certificate_notes(problem, undercut, c))),
    )
    for name, theirs, mine in pairs:
        ck.require(
            name,
            theirs == mine,
            f"the {name} is rebuilt from the exact values"
            if theirs == mine
            else f"the {name} differs from the one rebuilt from the exact values: {mine!r}",
            name,
        )


#: Numbers the prose may quote as documented constants of the method (the fixed point's
#: headroom 1.05, the rational sqrt(2) bound), beside the numbers verify checked.
PROSE_CONSTANTS = (1.05, 1.414214)

_TOKEN = re.compile(r"(?<![\w.^/])-?\d+(?:/\d+|(?:\.\d+)?(?:e[+-]?\d+)?)(?![\w.]*\w)")


def _numbers(node, out: list[float]) -> None:
    if isinstance(node, dict):
        for value in node.values():
            _numbers(value, out)
    elif isinstance(node, list | tuple):
        for value in node:
            _numbers(value, out)
    elif isinstance(node, bool):
        return
    elif isinstance(node, int | float):
        out.append(float(node))
    elif isinstance(node, str) and _RATIONAL.match(node):
        out.append(float(Fraction(node)))


_RATIONAL = re.compile(r"^-?[0-9]+(/[0-9]+)?$")


def _quoted(token: str, pool: list[float]) -> bool:
    """The token is one of the pool's numbers rounded to the token's digits (a p/q exactly)."""
    if "/" in token:
        t = float(Fraction(token))
        return any(abs(t - v) <= 1e-12 * abs(t) for v in pool)
    t = float(token)
    if t == 0:
        return any(v == 0 for v in pool)
    mantissa = token.lstrip("-").split("e")[0].replace(".", "").lstrip("0")
    unit = 10 ** (math.floor(math.log10(abs(t))) - max(len(mantissa), 1) + 1)
    # a number shown rounded outward (up or down) is within one unit of its last digit
    return any(abs(abs(t) - abs(v)) <= 1.01 * unit for v in pool)


def check_prose(ck, derived: list[float]) -> None:
    """Every number quoted in a condition's detail or a constant's how-text is a number
    verify checked (to the digits shown), a value it derived from them, or a documented
    constant. Small integers (0 to 9) without a decimal point are words, not claims."""
    cert = ck.cert
    pool: list[float] = list(derived) + list(PROSE_CONSTANTS)
    _numbers(
        {
            "constants": [(q.value, q.exact, q.lower, q.ratio) for q in cert.constants],
            "conditions": [(c.value, c.margin, c.exact) for c in cert.conditions],
            "matrices": ck.records["matrices"],
        },
        pool,
    )
    boxed = ck.cert.condition("bound_delta")
    if boxed is not None and "box_bound" in boxed.exact and ck.cert.constant("delta"):
        delta = ck.cert.constant("delta").value or 0.0
        if delta:  # the box comparison (advisory) quotes its ratio to delta
            pool.append(float(Fraction(boxed.exact["box_bound"])) / delta)
    texts = [(f"conditions[{c.key}].detail", c.detail) for c in cert.conditions]
    texts += [(f"constants[{q.name}].how", q.how) for q in cert.constants]
    for path, text in texts:
        for token in _TOKEN.findall(text):
            word = token.lstrip("-").isdigit() and abs(int(token)) < 10
            if not word and not _quoted(token, pool):
                ck.require(
                    "prose_numbers",
                    False,
                    f"{path} quotes {token}, which is no number verify checked: {text[:120]!r}",
                    path,
                )
    ck.record(
        "prose_numbers",
        True,
        "every number quoted in a detail or how-text is a checked number to its digits",
    )

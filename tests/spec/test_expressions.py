"""The safe expression parser: grammar, exactness, limits, and a round-trip property."""

from __future__ import annotations

import pytest
import sympy as sp
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from romsynth.core.errors import ExpressionError
from romsynth.spec.expressions import check_identifier, parse_expression

A, B, C = (sp.Symbol(n, real=True) for n in "abc")
NAMES = {"a": A, "b": B, "c": C}


# --------------------------------------------------------------------------- round trip
@st.composite
def decimal_literal(draw):
    """A decimal literal and its exact value built independently of the parser."""
    mantissa = draw(st.integers(0, 10**6))
    exponent = draw(st.integers(-8, 8))
    kind = draw(st.sampled_from(["int", "sci", "fixed"]))
    if kind == "int":
        return str(mantissa), sp.Integer(mantissa)
    if kind == "sci":
        return f"{mantissa}e{exponent}", sp.Integer(mantissa) * sp.Rational(10) ** exponent
    places = draw(st.integers(1, 6))
    whole, frac = divmod(mantissa, 10**places)
    return f"{whole}.{frac:0{places}d}", sp.Rational(mantissa, 10**places)


UNARY = {
    "sin": sp.sin,
    "cos": sp.cos,
    "exp": sp.exp,
    "tanh": sp.tanh,
    "atan": sp.atan,
    "sqrt": sp.sqrt,
}


def expressions(depth: int = 4):
    leaves = st.one_of(
        st.sampled_from([("a", A), ("b", B), ("c", C), ("pi", sp.pi)]),
        decimal_literal(),
    )

    def extend(children):
        binary = st.tuples(st.sampled_from(["+", "-", "*", "/"]), children, children).map(
            lambda t: (f"({t[1][0]}) {t[0]} ({t[2][0]})", _apply(t[0], t[1][1], t[2][1]))
        )
        power = st.tuples(children, st.integers(-3, 4)).map(
            lambda t: (f"({t[0][0]})**({t[1]})", _power(t[0][1], t[1]))
        )
        negate = children.map(lambda t: (f"-({t[0]})", -t[1]))
        call = st.tuples(st.sampled_from(sorted(UNARY)), children).map(
            lambda t: (f"{t[0]}({t[1][0]})", UNARY[t[0]](t[1][1]))
        )
        atan2 = st.tuples(children, children).map(
            lambda t: (f"atan2({t[0][0]}, {t[1][0]})", sp.atan2(t[0][1], t[1][1]))
        )
        return st.one_of(binary, power, negate, call, atan2)

    return st.recursive(leaves, extend, max_leaves=12)


def _power(base, n: int):
    """base**n, undefined (nan) when the base is: sympy's zoo**0 = nan**0 = 1 would hide a
    division by zero that the parser refuses."""
    if base.has(sp.zoo, sp.nan) or (base == 0 and n < 0):
        return sp.nan
    return base ** sp.Integer(n)


def _apply(op, left, right):
    return {"+": left + right, "-": left - right, "*": left * right, "/": left / right}[op]


@settings(max_examples=300, deadline=None)
@given(expressions())
def test_round_trip_matches_a_trusted_construction(pair) -> None:
    text, trusted = pair
    assume(not trusted.has(sp.zoo, sp.nan, sp.oo, -sp.oo))
    assume(all(max(len(str(abs(r.p))), len(str(r.q))) < 300 for r in trusted.atoms(sp.Rational)))
    assert parse_expression(text, NAMES) == trusted


# --------------------------------------------------------------------------- unit cases
@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("0.1", sp.Rational(1, 10)),
        ("1e-6", sp.Rational(1, 10**6)),
        ("2.5E+2", sp.Integer(250)),
        (".5", sp.Rational(1, 2)),
        ("pi/2", sp.pi / 2),
        ("a - b - c", A - B - C),
        ("a / b / c", A / (B * C)),
        ("-a**2", -(A**2)),
        ("2**3**2", sp.Integer(512)),
        ("Max(a, b, c)", sp.Max(A, B, C)),
    ],
)
def test_exact_values(text, expected) -> None:
    assert parse_expression(text, NAMES) == expected


def test_sympy_special_names_are_ordinary_symbols() -> None:
    names = {
        n: sp.Symbol(n, real=True)
        for n in ["E", "I", "N", "S", "Q", "O", "beta", "gamma", "zeta", "lambda_", "Symbol", "y"]
    }
    expr = parse_expression("E + I*N - S*Q + O + beta*gamma + zeta + lambda_ + Symbol + y", names)
    assert expr.free_symbols == set(names.values())
    assert sp.E not in expr.atoms() and sp.I not in expr.atoms()


def test_matrix_helpers() -> None:
    v = parse_expression("vector(a, b, c)", NAMES)
    assert v.shape == (3, 1)
    names = dict(NAMES, v=v, M=sp.ImmutableMatrix([[A, 1], [0, 2]]))
    assert parse_expression("dot(v, v)", names) == A**2 + B**2 + C**2
    assert parse_expression("inv(M) @ M", names).applyfunc(sp.simplify) == sp.eye(2)
    assert parse_expression("entry(M, 0, 1) + entry(v, 2)", names) == 1 + C
    assert parse_expression("transpose(M) * M", names) == sp.ImmutableMatrix([[A**2, A], [A, 5]])
    q = parse_expression("vector(1, 0, 0, 0)", {})
    rot = parse_expression("quat_rotation(q)", {"q": q})
    assert rot == sp.eye(3)


@pytest.mark.parametrize(
    ("text", "phrase"),
    [
        ("a + vector(a, b)", "between a scalar and a matrix"),
        ("sin(vector(a, b))", "of a matrix"),
        ("1/0", "not finite"),
        ("log(0)", "not finite"),
        ("inv(zeros(2, 2))", "singular"),
        ("inv(eye(5))", "up to 4x4"),
        ("entry(eye(2), 3, 0)", "outside"),
        ("a if b else c", "conditional"),
        ("a % b", "%"),
        ("a ^ b", "powers"),
        ("a // b", "floor division"),
        ("not a", "'not'"),
        ("f(a)", "unknown function"),
        ("", "empty"),
    ],
)
def test_refusals(text, phrase) -> None:
    with pytest.raises(ExpressionError, match=None) as info:
        parse_expression(text, NAMES)
    assert phrase in str(info.value)


@pytest.mark.parametrize("name", ["lambda", "for", "_x", "x.y", "sin", "pi", "a b", "1a", "é", ""])
def test_bad_identifiers(name) -> None:
    with pytest.raises(ExpressionError):
        check_identifier(name)


@pytest.mark.parametrize("name", ["x", "E", "beta", "q_1", "On", "no", "y"])
def test_good_identifiers(name) -> None:
    assert check_identifier(name) == name

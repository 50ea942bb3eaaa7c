"""romsynth's own expression language, parsed safely into sympy objects.

Expression text is parsed with Python's :mod:`ast` (``mode="eval"``) and every node is
rendered by one function per *allowed* node type; anything else is refused. User text
never reaches ``eval``, ``sympify`` or ``parse_expr``.

Grammar (the whole of it):

- numbers: decimal integers and decimal fractions with an optional exponent
  (``3``, ``0.25``, ``1e-6``); they become exact rationals (``0.1`` is 1/10);
- names: ASCII identifiers declared in the problem file; ``pi`` is the constant;
- operators: ``+ - * / **``, unary ``-`` and ``+``, ``@`` (matrix product);
  ``*`` between two matrices is also the matrix product;
- calls to the functions in :data:`SCALAR_FUNCTIONS` and :data:`MATRIX_FUNCTIONS`,
  positional arguments only.

Limits: :data:`MAX_TEXT` characters, :data:`MAX_NODES` syntax-tree nodes, nesting depth
:data:`MAX_DEPTH`, integer exponents up to :data:`MAX_EXPONENT` in magnitude, numeric
literals of at most :data:`MAX_LITERAL` characters with decimal exponents up to
:data:`MAX_DECIMAL_EXPONENT`, and no exact number with more than :data:`MAX_DIGITS` digits.

The *built* expression is bounded too, while it is built (every operator, call and name
is measured as its value is formed, before the next operation runs): at most
:data:`MAX_SIZE` nodes counted as a tree (a definition used twice counts twice: sympy
shares it in memory, but every later traversal walks it twice), a total polynomial degree
of at most :data:`MAX_DEGREE` (an upper bound computed node by node: deg(a*b) <= deg a +
deg b, deg(a**q) <= |q| deg a, a function of a non-constant argument counts as degree 1),
every exact number it contains below :data:`MAX_DIGITS` digits, and symbolic matrix
inverses nested at most :data:`MAX_INVERSE_NESTING` deep and at most
:data:`MAX_INVERSES` in one file (a :class:`Budget` shared by the file's expressions).
"""

from __future__ import annotations

import ast
import keyword
import math
import re
from collections.abc import Callable, Mapping
from fractions import Fraction

import sympy as sp

from romsynth.core.errors import ExpressionError

__all__ = [
    "Value",
    "parse_expression",
    "exact_constant",
    "check_identifier",
    "SCALAR_FUNCTIONS",
    "MATRIX_FUNCTIONS",
    "RESERVED_NAMES",
    "NONSMOOTH_FUNCTIONS",
    "MAX_TEXT",
    "MAX_NODES",
    "MAX_DEPTH",
    "MAX_EXPONENT",
    "MAX_SIZE",
    "MAX_DEGREE",
    "MAX_DIGITS",
    "MAX_INVERSES",
    "MAX_INVERSE_NESTING",
    "MAX_SIMPLIFY_OPS",
    "Budget",
]

Value = sp.Expr | sp.ImmutableMatrix

MAX_TEXT = 20_000
MAX_NODES = 5_000
MAX_DEPTH = 60
MAX_EXPONENT = 64
MAX_LITERAL = 40
MAX_DECIMAL_EXPONENT = 300
MAX_DIGITS = 400
MAX_INVERSE_SIZE = 4
MAX_SIZE = 20_000
"""Nodes of a built expression (or all entries of a matrix), counted as a tree."""
MAX_DEGREE = 64
"""Upper bound of the total polynomial degree of a built expression (see the module doc)."""
MAX_INVERSES = 8
"""Symbolic matrix inverses (``inv`` of a matrix with symbols) in one problem file."""
MAX_INVERSE_NESTING = 1
"""Symbolic inverses nested in one another (through definitions too): 1 means none."""
MAX_SIMPLIFY_OPS = 600
"""sympy's ``simplify`` only runs on expressions of at most this many operations."""
MAX_INVERSE_SIMPLIFY_OPS = 100
"""inv() simplifies the determinant only up to this many operations (trigonometric
simplification of a larger symbolic determinant takes tens of seconds)."""

_DIGIT_BOUND = 10**MAX_DIGITS

_IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_LEADING_ZERO = re.compile(r"(?<![\w.])0\d")
_DECIMAL = re.compile(r"(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")


def _atan2(y: sp.Expr, x: sp.Expr) -> sp.Expr:
    return sp.atan2(y, x)


SCALAR_FUNCTIONS: dict[str, tuple[Callable[..., sp.Expr], int | None]] = {
    "sin": (sp.sin, 1),
    "cos": (sp.cos, 1),
    "tan": (sp.tan, 1),
    "asin": (sp.asin, 1),
    "acos": (sp.acos, 1),
    "atan": (sp.atan, 1),
    "atan2": (_atan2, 2),
    "sinh": (sp.sinh, 1),
    "cosh": (sp.cosh, 1),
    "tanh": (sp.tanh, 1),
    "exp": (sp.exp, 1),
    "log": (sp.log, 1),
    "sqrt": (sp.sqrt, 1),
    "Abs": (sp.Abs, 1),
    "Max": (sp.Max, None),
    "Min": (sp.Min, None),
}
"""Scalar functions: name -> (sympy constructor, number of arguments or None for n-ary)."""

NONSMOOTH_FUNCTIONS = (sp.Abs, sp.Max, sp.Min, sp.sign, sp.Heaviside, sp.Piecewise)
"""Function classes refused where smoothness is required (h and kappa_d)."""

MATRIX_FUNCTIONS = (
    "transpose",
    "inv",
    "det",
    "dot",
    "cross",
    "norm",
    "vector",
    "entry",
    "eye",
    "zeros",
    "diag",
    "skew",
    "quat_rotation",
    "quat_product",
)
"""Matrix helpers; see :func:`_matrix_call` for their meaning."""

RESERVED_NAMES = frozenset(
    set(SCALAR_FUNCTIONS)
    | set(MATRIX_FUNCTIONS)
    | {"pi", "inf", "nan", "oo", "zoo", "True", "False", "None"}
)


def check_identifier(name: object) -> str:
    """Validate a user identifier and return it.

    Raises
    ------
    ExpressionError
        When the name is not an ASCII identifier, is a Python keyword, starts with an
        underscore or is reserved (a function name or ``pi``).
    """
    if not isinstance(name, str) or not name:
        raise ExpressionError("expected a name")
    if not name.isascii():
        raise ExpressionError(f"name {name!r} contains non-ASCII characters")
    if not _IDENTIFIER.match(name):
        raise ExpressionError(
            f"{name!r} is not a valid name (a letter, then letters, digits or '_')"
        )
    if len(name) > 64:
        raise ExpressionError(f"name {name[:20]!r}... is longer than 64 characters")
    if keyword.iskeyword(name) or keyword.issoftkeyword(name):
        raise ExpressionError(f"{name!r} is a reserved word of the expression language")
    if name in RESERVED_NAMES:
        raise ExpressionError(f"{name!r} is reserved (a function name or constant)")
    return name


class Budget:
    """The measures of one problem file's expressions, shared while they are built.

    :meth:`measure` gives a value's tree size and degree bound; every node is measured
    once (a memo keyed by the node itself, kept alive), so measuring a value built from
    measured parts costs only its new nodes, whatever its size as a tree. The inverse
    counters track symbolic ``inv`` calls across the file and their nesting through
    definitions (:attr:`name_inverse_depth`, filled by the loader).
    """

    def __init__(self) -> None:
        self._memo: dict[int, tuple[object, int, int]] = {}
        self.inverses = 0
        self.inverse_depth = 0
        self.name_inverse_depth: dict[str, int] = {}

    def measure(self, value: Value) -> tuple[int, int]:
        """(nodes as a tree, degree bound) of a value; a matrix sums sizes, maxes degrees.

        Raises
        ------
        ExpressionError
            When an exact number in it has more than :data:`MAX_DIGITS` digits.
        """
        if is_matrix(value):
            size = degree = 0
            for entry in value:
                s, d = self._scalar(entry)
                size += s
                degree = max(degree, d)
            return size, degree
        return self._scalar(value)

    def check(self, value: Value) -> Value:
        """``value`` when it is within :data:`MAX_SIZE` and :data:`MAX_DEGREE`."""
        size, degree = self.measure(value)
        if size > MAX_SIZE:
            raise ExpressionError(
                f"the expression grows to {size} nodes (definitions expanded), more than the "
                f"limit of {MAX_SIZE}"
            )
        if degree > MAX_DEGREE:
            raise ExpressionError(
                f"the expression's polynomial degree may reach {degree}, more than the limit "
                f"of {MAX_DEGREE}"
            )
        return value

    def _scalar(self, expr: object) -> tuple[int, int]:
        memo = self._memo
        hit = memo.get(id(expr))
        if hit is not None:
            return hit[1], hit[2]
        if not isinstance(expr, sp.Basic):
            raise ExpressionError(f"unexpected value of type {type(expr).__name__}")
        stack: list[tuple[sp.Basic, bool]] = [(expr, False)]
        while stack:
            node, ready = stack.pop()
            if id(node) in memo:
                continue
            if not ready:
                stack.append((node, True))
                stack.extend((a, False) for a in node.args if id(a) not in memo)
                continue
            memo[id(node)] = (node, *self._node(node))
        hit = memo[id(expr)]
        return hit[1], hit[2]

    def _node(self, node: sp.Basic) -> tuple[int, int]:
        args = node.args
        if not args:
            if isinstance(node, sp.Rational):
                if abs(node.p) >= _DIGIT_BOUND or node.q >= _DIGIT_BOUND:
                    raise ExpressionError(f"an exact number with more than {MAX_DIGITS} digits")
                return 1, 0
            return 1, (1 if isinstance(node, sp.Symbol) else 0)
        parts = [self._memo[id(a)] for a in args]
        size = 1 + sum(p[1] for p in parts)
        degrees = [p[2] for p in parts]
        if isinstance(node, sp.Add):
            degree = max(degrees)
        elif isinstance(node, sp.Mul):
            degree = sum(degrees)
        elif isinstance(node, sp.Pow) and isinstance(args[1], sp.Rational):
            q = args[1]
            degree = -(-abs(q.p) * degrees[0] // q.q)  # ceil(|q| deg(base))
        else:  # a function, a symbolic power: a new generator of degree 1 (0 if constant)
            degree = 1 if max(degrees) else 0
        return size, degree


def parse_expression(
    text: object, names: Mapping[str, Value], budget: Budget | None = None
) -> Value:
    """Parse expression text into a sympy expression or immutable matrix.

    ``budget`` carries the measures shared by one file's expressions (a fresh one when
    omitted). Every exception of the computation (an int-to-str conversion limit, an
    overflow, a recursion limit) is an :class:`ExpressionError`, never a traceback.
    """
    try:
        return _parse_expression(text, names, budget or Budget())
    except ExpressionError:
        raise
    except RecursionError:
        raise ExpressionError("expression too deeply nested or too large to build") from None
    except (ValueError, TypeError, ArithmeticError) as exc:
        detail = str(exc)
        detail = detail if len(detail) <= 100 else detail[:97] + "..."
        raise ExpressionError(f"the expression cannot be built exactly ({detail})") from None


def exact_constant(text: object) -> sp.Expr:
    """An exact number recorded as text: ``p/q`` or a constant such as ``-sqrt(10)``.

    Read with the safe parser (no names but ``pi`` and ``E``, no ``sympify``); anything
    that is not a finite real constant raises :class:`ExpressionError`.
    """
    value = parse_expression(text, {"E": sp.E})
    if not isinstance(value, sp.Expr) or value.free_symbols or not value.is_number:
        raise ExpressionError(f"{str(text)[:60]!r} is not an exact constant")
    if value.is_real is False or value.has(sp.oo, -sp.oo, sp.zoo, sp.nan):
        raise ExpressionError(f"{str(text)[:60]!r} is not a finite real constant")
    return value


def _parse_expression(text: object, names: Mapping[str, Value], budget: Budget) -> Value:
    """Parse expression text into a sympy expression or immutable matrix.

    Parameters
    ----------
    text
        The expression, as read from the problem file.
    names
        Every name the expression may use, mapped to its sympy value (a symbol, an
        exact constant or a matrix from ``definitions``).

    Returns
    -------
    sympy.Expr or sympy.ImmutableMatrix

    Raises
    ------
    ExpressionError
        With a message saying what is refused and why.
    """
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression, got {type(text).__name__}")
    source = text.strip()
    if not source:
        raise ExpressionError("empty expression")
    if len(source) > MAX_TEXT:
        raise ExpressionError(f"expression longer than {MAX_TEXT} characters")
    if not source.isascii():
        bad = next(ch for ch in source if not ch.isascii())
        raise ExpressionError(f"non-ASCII character {bad!r} (U+{ord(bad):04X}) in expression")
    _check_bracket_depth(source)
    if _LEADING_ZERO.search(source):
        raise ExpressionError(
            "numbers with leading zeros (such as 010) are not allowed: YAML 1.1 reads them "
            "as octal; write the decimal number you mean"
        )
    try:
        tree = ast.parse(source, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"not a valid expression: {exc.msg}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExpressionError("expression too deeply nested or too large") from None
    count = sum(1 for _ in ast.walk(tree))
    if count > MAX_NODES:
        raise ExpressionError(f"expression has {count} syntax nodes, more than {MAX_NODES}")
    renderer = _Renderer(source, names, budget)
    value = renderer.render(tree.body, 0)
    if value.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise ExpressionError("the expression is not finite (a division by zero?)")
    _check_number_sizes(value)
    return value


def _check_bracket_depth(source: str) -> None:
    depth = 0
    for ch in source:
        if ch in "([{":
            depth += 1
            if depth > MAX_DEPTH:
                raise ExpressionError(f"brackets nested deeper than {MAX_DEPTH}")
        elif ch in ")]}":
            depth -= 1


def _check_number_sizes(value: Value) -> None:
    atoms = value.atoms(sp.Rational) if hasattr(value, "atoms") else set()
    for atom in atoms:  # integer comparisons: no int-to-str conversion of a huge number
        if abs(atom.p) >= _DIGIT_BOUND or atom.q >= _DIGIT_BOUND:
            raise ExpressionError(f"an exact number with more than {MAX_DIGITS} digits")


def _digits(n: int) -> int:
    """Decimal digits of ``abs(n)`` (an upper bound for huge numbers, without str())."""
    n = abs(n)
    if n < _DIGIT_BOUND:
        return len(str(n))
    return n.bit_length() * 30103 // 100000 + 1


def is_matrix(value: object) -> bool:
    return isinstance(value, sp.MatrixBase)


class _Renderer:
    """One method per allowed ``ast`` node type; everything else is refused."""

    def __init__(self, source: str, names: Mapping[str, Value], budget: Budget) -> None:
        self.source = source
        self.names = names
        self.budget = budget

    def render(self, node: ast.AST, depth: int) -> Value:
        if depth > MAX_DEPTH:
            raise ExpressionError(f"expression nested deeper than {MAX_DEPTH}")
        method = getattr(self, "_" + type(node).__name__, None)
        if method is None:
            raise ExpressionError(_refusal(node))
        return self.budget.check(method(node, depth + 1))  # measured as it is formed

    # -- leaves -------------------------------------------------------------------
    def _Constant(self, node: ast.Constant, depth: int) -> Value:  # noqa: N802
        value = node.value
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ExpressionError(f"literal {value!r} is not allowed: only decimal numbers")
        text = ast.get_source_segment(self.source, node) or repr(value)
        return _exact_number(text)

    def _Name(self, node: ast.Name, depth: int) -> Value:  # noqa: N802
        name = node.id
        if name == "pi":
            return sp.pi
        if name.startswith("_"):
            raise ExpressionError(f"name {name!r} is not allowed (leading underscore)")
        if name not in self.names:
            known = ", ".join(sorted(self.names)) or "none"
            raise ExpressionError(f"undeclared name {name!r} (declared here: {known})")
        nested = self.budget.name_inverse_depth.get(name, 0)
        self.budget.inverse_depth = max(self.budget.inverse_depth, nested)
        return self.names[name]

    # -- operators ------------------------------------------------------------------
    def _UnaryOp(self, node: ast.UnaryOp, depth: int) -> Value:  # noqa: N802
        operand = self.render(node.operand, depth)
        if isinstance(node.op, ast.USub):
            return -operand
        if isinstance(node.op, ast.UAdd):
            return operand
        raise ExpressionError(_refusal(node.op))

    def _BinOp(self, node: ast.BinOp, depth: int) -> Value:  # noqa: N802
        # A chain a + b - c + ... (or a * b / c ...) is a left-deep tree: walk its spine
        # iteratively so that long sums do not count as deep nesting.
        group = _PRECEDENCE.get(type(node.op))
        spine: list[ast.BinOp] = []
        current: ast.AST = node
        while (
            isinstance(current, ast.BinOp)
            and group is not None
            and _PRECEDENCE.get(type(current.op)) == group
        ):
            spine.append(current)
            current = current.left
        if not spine:
            return self._binary(node.op, self.render(node.left, depth), node.right, depth)
        value = self.render(current, depth)
        for link in reversed(spine):
            value = self._binary(link.op, value, link.right, depth)
        return value

    def _binary(self, op_node: ast.operator, left: Value, right_node: ast.AST, depth: int) -> Value:
        right = self.render(right_node, depth)
        return self.budget.check(self._combine(op_node, left, right))

    def _combine(self, op_node: ast.operator, left: Value, right: Value) -> Value:
        op = type(op_node)
        if op is ast.Add or op is ast.Sub:
            _same_shape(left, right, "+" if op is ast.Add else "-")
            return left + right if op is ast.Add else left - right
        if op is ast.Mult or op is ast.MatMult:
            return _multiply(left, right, op is ast.MatMult, self.budget)
        if op is ast.Div:
            if is_matrix(right):
                raise ExpressionError("division by a matrix: use inv(...)")
            return left / right
        if op is ast.Pow:
            return _power(left, right, self.budget)
        raise ExpressionError(_refusal(op_node))

    # -- calls ------------------------------------------------------------------------
    def _Call(self, node: ast.Call, depth: int) -> Value:  # noqa: N802
        if not isinstance(node.func, ast.Name):
            raise ExpressionError("only calls of named functions are allowed, e.g. sin(x)")
        name = node.func.id
        if node.keywords:
            raise ExpressionError(f"{name}(): keyword arguments are not allowed")
        if any(isinstance(arg, ast.Starred) for arg in node.args):
            raise ExpressionError(f"{name}(): starred arguments are not allowed")
        if name in SCALAR_FUNCTIONS:
            args = [self.render(arg, depth) for arg in node.args]
            return _scalar_call(name, args)
        if name in MATRIX_FUNCTIONS:
            if name in ("entry", "eye", "zeros"):
                return _index_call(name, node.args, self, depth)
            if name == "inv":
                return self._inverse(node, depth)
            args = [self.render(arg, depth) for arg in node.args]
            if name == "det" and len(args) == 1:
                _check_det_size(args[0], self.budget, "det")
            return _matrix_call(name, args)
        if name in self.names:
            raise ExpressionError(f"{name!r} is a declared value, not a function")
        raise ExpressionError(
            f"unknown function {name!r} (allowed: "
            + ", ".join(sorted(SCALAR_FUNCTIONS) + sorted(MATRIX_FUNCTIONS))
            + ")"
        )

    def _inverse(self, node: ast.Call, depth: int) -> Value:
        """inv(M): symbolic inverses are counted and their nesting capped before any work."""
        budget = self.budget
        outer = budget.inverse_depth
        budget.inverse_depth = 0
        args = [self.render(arg, depth) for arg in node.args]
        inner = budget.inverse_depth
        m = _square(_one(args, "inv"), "inv")
        if m.shape[0] > MAX_INVERSE_SIZE:
            raise ExpressionError(
                f"inv() only of matrices up to {MAX_INVERSE_SIZE}x{MAX_INVERSE_SIZE}"
            )
        level = inner
        if m.free_symbols:
            level += 1
            if level > MAX_INVERSE_NESTING:
                raise ExpressionError(
                    f"inv() of a symbolic matrix that already contains a symbolic inverse "
                    f"(nesting depth {level}, limit {MAX_INVERSE_NESTING}): the entries would "
                    "grow without bound"
                )
            budget.inverses += 1
            if budget.inverses > MAX_INVERSES:
                raise ExpressionError(
                    f"more than {MAX_INVERSES} inverses of symbolic matrices in the problem file"
                )
        budget.inverse_depth = max(outer, level)
        _check_det_size(m, budget, "inv", adjugate=True)
        return _inv_of(m)


def _check_det_size(m: Value, budget: Budget, name: str, adjugate: bool = False) -> None:
    """Refuse a det/inv whose expanded result would exceed MAX_SIZE, before computing it."""
    m = _square(m, name)
    n = m.shape[0]
    if n > MAX_INVERSE_SIZE:
        raise ExpressionError(
            f"{name}() only of matrices up to {MAX_INVERSE_SIZE}x{MAX_INVERSE_SIZE}"
        )
    largest = max(budget.measure(entry)[0] for entry in m) + 1
    det = math.factorial(n) * n * largest
    predicted = det * (n * n + 1) if adjugate else det  # every entry of adj(M)/det(M)
    if m.free_symbols and predicted > MAX_SIZE:
        raise ExpressionError(
            f"{name}() of this {n}x{n} symbolic matrix may grow to {predicted} nodes, more "
            f"than the limit of {MAX_SIZE}"
        )


_PRECEDENCE = {
    ast.Add: "sum",
    ast.Sub: "sum",
    ast.Mult: "product",
    ast.Div: "product",
    ast.MatMult: "product",
}


def _refusal(node: ast.AST) -> str:
    kinds = {
        "Attribute": "attribute access (a.b) is not allowed",
        "Subscript": "subscripts (a[i]) are not allowed: use entry(M, i, j) or a definition",
        "Lambda": "lambda is not allowed",
        "Compare": "comparisons are not allowed in expressions",
        "BoolOp": "boolean operators are not allowed",
        "IfExp": "conditional expressions are not allowed",
        "List": "list literals are not allowed inside an expression: use vector(...)",
        "Tuple": "tuples are not allowed: use vector(...)",
        "Dict": "dictionaries are not allowed",
        "Set": "sets are not allowed",
        "JoinedStr": "strings are not allowed",
        "NamedExpr": "assignment is not allowed",
        "Await": "await is not allowed",
        "GeneratorExp": "comprehensions are not allowed",
        "ListComp": "comprehensions are not allowed",
        "SetComp": "comprehensions are not allowed",
        "DictComp": "comprehensions are not allowed",
        "Yield": "yield is not allowed",
        "Starred": "starred expressions are not allowed",
        "FloorDiv": "floor division (//) is not allowed",
        "Mod": "the % operator is not allowed",
        "BitAnd": "bitwise operators are not allowed",
        "BitOr": "bitwise operators are not allowed",
        "BitXor": "'^' is not allowed: write powers as a**b",
        "LShift": "shift operators are not allowed",
        "RShift": "shift operators are not allowed",
        "Invert": "the ~ operator is not allowed",
        "Not": "'not' is not allowed",
    }
    name = type(node).__name__
    return kinds.get(name, f"{name} is not allowed in expressions")


def _exact_number(text: str) -> sp.Rational:
    if len(text) > MAX_LITERAL:
        raise ExpressionError(f"numeric literal longer than {MAX_LITERAL} characters")
    if not _DECIMAL.match(text):
        raise ExpressionError(
            f"numeric literal {text!r} is not a plain decimal number (no hex, octal, '_' or j)"
        )
    mantissa, _, exponent = text.lower().partition("e")
    if exponent and abs(int(exponent)) > MAX_DECIMAL_EXPONENT:
        raise ExpressionError(f"decimal exponent in {text!r} exceeds {MAX_DECIMAL_EXPONENT}")
    frac = Fraction(text)
    return sp.Rational(frac.numerator, frac.denominator)


def _same_shape(left: Value, right: Value, op: str) -> None:
    if is_matrix(left) != is_matrix(right):
        raise ExpressionError(f"'{op}' between a scalar and a matrix")
    if is_matrix(left) and left.shape != right.shape:
        raise ExpressionError(f"'{op}' between shapes {left.shape} and {right.shape}")


def _multiply(left: Value, right: Value, matmul: bool, budget: Budget) -> Value:
    if is_matrix(left) and is_matrix(right):
        if left.shape[1] != right.shape[0]:
            raise ExpressionError(f"matrix product of shapes {left.shape} and {right.shape}")
        rows, inner = left.shape
        cols = right.shape[1]
        predicted = (
            rows * cols * 2 * inner
            + cols * budget.measure(left)[0]
            + rows * budget.measure(right)[0]
        )
        if predicted > MAX_SIZE:
            raise ExpressionError(
                f"the matrix product may grow to {predicted} nodes, more than the limit of "
                f"{MAX_SIZE}"
            )
        return sp.ImmutableMatrix(left * right)
    if matmul:
        raise ExpressionError("'@' needs two matrices")
    return left * right


def _power(base: Value, exponent: Value, budget: Budget) -> Value:
    if is_matrix(base) or is_matrix(exponent):
        raise ExpressionError("powers of matrices are not allowed")
    if exponent.is_number:
        if exponent.is_real is False:
            raise ExpressionError("complex exponent")
        if exponent.is_Rational:
            too_large = abs(exponent) > MAX_EXPONENT  # exact: no float of a huge number
        else:
            try:
                too_large = not abs(float(exponent)) <= MAX_EXPONENT
            except (TypeError, ValueError, OverflowError):
                raise ExpressionError("the exponent has no finite real value") from None
        if too_large:
            raise ExpressionError(f"exponent larger than {MAX_EXPONENT} in magnitude")
        if exponent.is_Rational:
            degree = budget.measure(base)[1]
            predicted = -(-abs(exponent.p) * degree // exponent.q)
            if predicted > MAX_DEGREE:
                raise ExpressionError(
                    f"the power's polynomial degree may reach {predicted}, more than the limit "
                    f"of {MAX_DEGREE}"
                )
    if base.is_number and exponent.is_number and base.is_Rational and exponent.is_Integer:
        digits = max(_digits(base.p), _digits(base.q))
        if digits * abs(int(exponent)) > MAX_DIGITS:
            raise ExpressionError(
                f"the number raised to the power {exponent} would have more than {MAX_DIGITS} "
                "digits"
            )
    if base == 0 and exponent.is_number and exponent.is_negative:
        raise ExpressionError("zero raised to a negative power")
    return base**exponent


def _scalar_call(name: str, args: list[Value]) -> sp.Expr:
    func, arity = SCALAR_FUNCTIONS[name]
    if arity is not None and len(args) != arity:
        raise ExpressionError(f"{name}() takes {arity} argument(s), got {len(args)}")
    if arity is None and len(args) < 2:
        raise ExpressionError(f"{name}() takes at least 2 arguments")
    if any(is_matrix(a) for a in args):
        raise ExpressionError(f"{name}() of a matrix: apply it to scalars")
    value = func(*args)
    if value.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise ExpressionError(f"{name}() of these arguments is not finite")
    return value


def _literal_int(node: ast.AST, what: str) -> int:
    if not (isinstance(node, ast.Constant) and type(node.value) is int):
        raise ExpressionError(f"{what} must be a non-negative integer literal")
    if not 0 <= node.value <= 64:
        raise ExpressionError(f"{what} must lie in 0..64")
    return node.value


def _index_call(name: str, nodes: list[ast.AST], renderer: _Renderer, depth: int) -> Value:
    if name == "eye":
        if len(nodes) != 1:
            raise ExpressionError("eye(n) takes one argument")
        n = _literal_int(nodes[0], "eye(n): n")
        if n < 1:
            raise ExpressionError("eye(n): n must be at least 1")
        return sp.ImmutableMatrix(sp.eye(n))
    if name == "zeros":
        if len(nodes) != 2:
            raise ExpressionError("zeros(rows, cols) takes two arguments")
        rows, cols = (_literal_int(n, "zeros(): size") for n in nodes)
        if rows < 1 or cols < 1:
            raise ExpressionError("zeros(rows, cols): sizes must be at least 1")
        return sp.ImmutableMatrix(sp.zeros(rows, cols))
    if len(nodes) not in (2, 3):
        raise ExpressionError("entry(M, i, j) or entry(v, i) (0-based integer literals)")
    matrix = renderer.render(nodes[0], depth)
    if not is_matrix(matrix):
        raise ExpressionError("entry(): the first argument must be a vector or matrix")
    i = _literal_int(nodes[1], "entry(): index")
    j = _literal_int(nodes[2], "entry(): index") if len(nodes) == 3 else 0
    if len(nodes) == 2 and matrix.shape[1] != 1:
        raise ExpressionError("entry(v, i) needs a column vector; use entry(M, i, j)")
    if i >= matrix.shape[0] or j >= matrix.shape[1]:
        raise ExpressionError(f"entry(): index ({i}, {j}) outside shape {matrix.shape}")
    return matrix[i, j]


def _as_vector(value: Value, name: str, length: int | None = None) -> sp.ImmutableMatrix:
    if not is_matrix(value) or value.shape[1] != 1:
        raise ExpressionError(f"{name}() needs column vectors")
    if length is not None and value.shape[0] != length:
        raise ExpressionError(f"{name}() needs vectors of length {length}, got {value.shape[0]}")
    return value


def _matrix_call(name: str, args: list[Value]) -> Value:
    handler = _MATRIX_HANDLERS[name]
    return handler(args)


def _one(args: list[Value], name: str) -> Value:
    if len(args) != 1:
        raise ExpressionError(f"{name}() takes one argument")
    return args[0]


def _transpose(args: list[Value]) -> Value:
    m = _one(args, "transpose")
    if not is_matrix(m):
        raise ExpressionError("transpose() of a scalar")
    return m.T


def _square(m: Value, name: str) -> sp.ImmutableMatrix:
    if not is_matrix(m) or m.shape[0] != m.shape[1]:
        raise ExpressionError(f"{name}() needs a square matrix")
    return m


def _inv(args: list[Value]) -> Value:
    m = _square(_one(args, "inv"), "inv")
    if m.shape[0] > MAX_INVERSE_SIZE:
        raise ExpressionError(f"inv() only of matrices up to {MAX_INVERSE_SIZE}x{MAX_INVERSE_SIZE}")
    return _inv_of(m)


def _inv_of(m: sp.ImmutableMatrix) -> Value:
    # Laplace expansion from 3x3 on: its size is the one _check_det_size predicts, where
    # sympy's default (Bareiss, cancelling at each step) takes seconds on symbolic entries
    method = "bareiss" if m.shape[0] <= 2 else "laplace"
    det = m.det(method=method)
    if det != 0 and sp.count_ops(det) <= MAX_INVERSE_SIMPLIFY_OPS:
        det = sp.simplify(det)
    if det == 0 or det.is_zero:
        raise ExpressionError("inv() of a singular matrix (determinant is zero)")
    adjugate = m.adjugate() if m.shape[0] <= 2 else m.adjugate(method="laplace")
    return sp.ImmutableMatrix(adjugate / det)


def _det(args: list[Value]) -> Value:
    m = _square(_one(args, "det"), "det")
    if m.shape[0] > MAX_INVERSE_SIZE:
        raise ExpressionError(f"det() only of matrices up to {MAX_INVERSE_SIZE}x{MAX_INVERSE_SIZE}")
    return m.det() if m.shape[0] <= 2 else m.det(method="laplace")


def _dot(args: list[Value]) -> Value:
    if len(args) != 2:
        raise ExpressionError("dot(a, b) takes two vectors")
    a = _as_vector(args[0], "dot")
    b = _as_vector(args[1], "dot", a.shape[0])
    return (a.T * b)[0, 0]


def _cross(args: list[Value]) -> Value:
    if len(args) != 2:
        raise ExpressionError("cross(a, b) takes two 3-vectors")
    a = _as_vector(args[0], "cross", 3)
    b = _as_vector(args[1], "cross", 3)
    return sp.ImmutableMatrix(a.cross(b))


def _norm(args: list[Value]) -> Value:
    v = _as_vector(_one(args, "norm"), "norm")
    return sp.sqrt((v.T * v)[0, 0])


def _vector(args: list[Value]) -> Value:
    if not args:
        raise ExpressionError("vector() needs at least one entry")
    entries: list[sp.Expr] = []
    for arg in args:
        if is_matrix(arg):
            entries.extend(_as_vector(arg, "vector"))
        else:
            entries.append(arg)
    return sp.ImmutableMatrix(entries)


def _diag(args: list[Value]) -> Value:
    if not args or any(is_matrix(a) for a in args):
        raise ExpressionError("diag(a, b, ...) takes scalars")
    return sp.ImmutableMatrix(sp.diag(*args))


def _skew(args: list[Value]) -> Value:
    v = _as_vector(_one(args, "skew"), "skew", 3)
    x, y, z = v
    return sp.ImmutableMatrix([[0, -z, y], [z, 0, -x], [-y, x, 0]])


def _quat_rotation(args: list[Value]) -> Value:
    """Rotation matrix of a unit quaternion q = (w, x, y, z), scalar first (Hamilton)."""
    q = _as_vector(_one(args, "quat_rotation"), "quat_rotation", 4)
    w, x, y, z = q
    return sp.ImmutableMatrix(
        [
            [1 - 2 * (y**2 + z**2), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x**2 + z**2), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x**2 + y**2)],
        ]
    )


def _quat_product(args: list[Value]) -> Value:
    """Hamilton product p (x) q of quaternions given scalar first."""
    if len(args) != 2:
        raise ExpressionError("quat_product(p, q) takes two 4-vectors")
    p = _as_vector(args[0], "quat_product", 4)
    q = _as_vector(args[1], "quat_product", 4)
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return sp.ImmutableMatrix(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


_MATRIX_HANDLERS: dict[str, Callable[[list[Value]], Value]] = {
    "transpose": _transpose,
    "inv": _inv,
    "det": _det,
    "dot": _dot,
    "cross": _cross,
    "norm": _norm,
    "vector": _vector,
    "diag": _diag,
    "skew": _skew,
    "quat_rotation": _quat_rotation,
    "quat_product": _quat_product,
}

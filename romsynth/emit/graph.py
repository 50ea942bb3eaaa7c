"""A small branch-aware expression DAG: read from casadi, differentiated, scheduled.

The emitted functions are assembled from casadi SX graphs (the filter's own guarded graph
``RomFilter.function``, the form the simulation runs, and the problem's expressions
translated object by object), read back instruction by instruction
(``Function.instruction_id`` and friends) into a :class:`Builder`:

- every value is a :class:`Node`, hash-consed (identical operations on identical operands
  are one node), so graphs read separately and composed (kappa at y = pi(x)) share work;
- casadi's ``if_else(c, x, y)``, which SX stores as ``if_else_zero(c, x) +
  if_else_zero(!c, y)``, becomes one ``select(c, x, y)``;
- :meth:`Builder.derivative` is forward-mode AD on this DAG, with the derivative of a
  select the select of the derivatives, so a branch's derivative lives in that branch
  (casadi's own AD multiplies unguarded partials such as ``-(a/b)/b`` by a zero adjoint
  outside the branch: harmless in C, an exception in Python's ``math``);
- :func:`schedule` gives every node a *guard*: the branch literals ``(condition, side)``
  common to all its uses (a select's operands are needed only on their side of its
  condition; a select whose condition an enclosing guard decides is an alias), and an
  order (operands and guard conditions first, statements with the same guard together).
  The printers emit guarded statements inside real ``if``/``else`` blocks, so a guarded
  value (``N / s`` where ``s > 0``, the softplus tail cut, ``+inf`` where the filter is
  undefined) is never computed outside its condition: no division by zero, no dead-branch
  NaN, and Python's ``math`` sees only the values the guards admit.

Guards are keyed by the condition node, not by the select, so the value and the
derivative of a branch (two selects on one condition) share one block.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca

__all__ = ["Node", "Program", "Builder", "schedule", "GraphError"]

UNARY: dict[int, str] = {
    ca.OP_ASSIGN: "assign",
    ca.OP_NEG: "neg",
    ca.OP_EXP: "exp",
    ca.OP_LOG: "log",
    ca.OP_SQRT: "sqrt",
    ca.OP_SQ: "sq",
    ca.OP_TWICE: "twice",
    ca.OP_SIN: "sin",
    ca.OP_COS: "cos",
    ca.OP_TAN: "tan",
    ca.OP_ASIN: "asin",
    ca.OP_ACOS: "acos",
    ca.OP_ATAN: "atan",
    ca.OP_NOT: "not",
    ca.OP_FLOOR: "floor",
    ca.OP_CEIL: "ceil",
    ca.OP_FABS: "fabs",
    ca.OP_SIGN: "sign",
    ca.OP_ERF: "erf",
    ca.OP_INV: "inv",
    ca.OP_SINH: "sinh",
    ca.OP_COSH: "cosh",
    ca.OP_TANH: "tanh",
    ca.OP_ASINH: "asinh",
    ca.OP_ACOSH: "acosh",
    ca.OP_ATANH: "atanh",
    ca.OP_LOG1P: "log1p",
    ca.OP_EXPM1: "expm1",
}
BINARY: dict[int, str] = {
    ca.OP_ADD: "add",
    ca.OP_SUB: "sub",
    ca.OP_MUL: "mul",
    ca.OP_DIV: "div",
    ca.OP_POW: "pow",
    ca.OP_CONSTPOW: "pow",
    ca.OP_LT: "lt",
    ca.OP_LE: "le",
    ca.OP_EQ: "eq",
    ca.OP_NE: "ne",
    ca.OP_AND: "and",
    ca.OP_OR: "or",
    ca.OP_FMOD: "fmod",
    ca.OP_COPYSIGN: "copysign",
    ca.OP_FMIN: "fmin",
    ca.OP_FMAX: "fmax",
    ca.OP_ATAN2: "atan2",
    ca.OP_HYPOT: "hypot",
    ca.OP_REMAINDER: "remainder",
}
BOOLEAN = frozenset({"lt", "le", "eq", "ne", "and", "or", "not"})
# piecewise constant: zero derivative
_FLAT = frozenset(BOOLEAN | {"floor", "ceil", "sign"})

_FOLD = {
    "add": lambda p, q: p + q,
    "sub": lambda p, q: p - q,
    "mul": lambda p, q: p * q,
    "div": lambda p, q: p / q,
    "neg": lambda p: -p,
    "twice": lambda p: 2.0 * p,
    "sq": lambda p: p * p,
    "inv": lambda p: 1.0 / p,
}

Context = tuple[tuple[int, bool], ...]


class GraphError(ValueError):
    """An operation the printers (or the AD) do not know."""


@dataclass(frozen=True)
class Node:
    """One value: ``const`` (``value``), ``input`` (``index``), ``select`` or an operation.

    ``boolean`` marks comparisons and logical operations (0/1 values).
    """

    op: str
    args: tuple[int, ...] = ()
    value: float = 0.0
    index: int = 0
    boolean: bool = False


@dataclass(frozen=True)
class Program:
    """A scheduled DAG: ``nodes`` in topological order, ``outputs`` (node ids).

    Attributes
    ----------
    nodes
        Every node, operands before users.
    outputs
        The node id of each output element, in order.
    n_inputs
        Length of the input vector.
    guard
        ``node id -> guard`` for every scheduled (non-atomic, reachable) node: the
        ``(condition node, branch)`` literals, sorted by condition, under which it is
        computed.
    order
        The statements (node ids) in the order they are printed: operands and guard
        conditions first, nodes with the same guard kept together.
    """

    nodes: tuple[Node, ...]
    outputs: tuple[int, ...]
    n_inputs: int
    guard: dict[int, Context]
    order: tuple[int, ...]

    def decided(self, i: int) -> int | None:
        """For a select whose condition its own guard decides: the operand it equals."""
        node = self.nodes[i]
        if node.op != "select":
            return None
        c, a, b = node.args
        g = dict(self.guard.get(i, ()))
        return None if c not in g else (a if g[c] else b)


class Builder:
    """Hash-consed DAG under construction (module docstring)."""

    def __init__(self) -> None:
        self.nodes: list[Node] = []
        self._index: dict[tuple, int] = {}

    # ------------------------------------------------------------------ construction
    def _add(self, node: Node) -> int:
        key = (node.op, node.args, float.hex(node.value), node.index)
        found = self._index.get(key)
        if found is not None:
            return found
        self.nodes.append(node)
        self._index[key] = len(self.nodes) - 1
        return len(self.nodes) - 1

    def const(self, value: float) -> int:
        return self._add(Node("const", value=float(value)))

    def input(self, index: int) -> int:
        return self._add(Node("input", index=int(index)))

    def inputs(self, count: int) -> list[int]:
        return [self.input(i) for i in range(count)]

    def value(self, i: int) -> float | None:
        n = self.nodes[i]
        return n.value if n.op == "const" else None

    def op(self, name: str, *args: int) -> int:
        """An operation node (``assign`` is the identity; two if_else_zero merge)."""
        if name == "assign":
            return args[0]
        if name == "add":
            merged = self._merge_selects(*args)
            if merged is not None:
                return merged
        folded = self._fold(name, args)
        if folded is None:
            folded = self._identity(name, args)
        if folded is not None:
            return folded
        return self._add(Node(name, tuple(args), boolean=name in BOOLEAN))

    def _identity(self, name: str, args: Sequence[int]) -> int | None:
        """x + 0, 0 + x, x - 0, 1 * x, x * 1 -> x; 0 * x -> 0 (products of the assembly)."""
        if len(args) != 2 or name not in ("add", "sub", "mul"):
            return None
        p, q = (self.value(j) for j in args)
        if name in ("add", "sub") and q == 0.0:
            return args[0]
        if name == "add" and p == 0.0:
            return args[1]
        if name == "mul":
            if p == 1.0:
                return args[1]
            if q == 1.0:
                return args[0]
            if p == 0.0 or q == 0.0:
                return self.const(0.0)
        return None

    def _fold(self, name: str, args: Sequence[int]) -> int | None:
        """Constant arithmetic of the AD rules, when finite (casadi folds its own)."""
        values = [self.value(j) for j in args]
        if name not in _FOLD or any(v is None for v in values):
            return None
        try:
            out = _FOLD[name](*values)
        except (ArithmeticError, ValueError):
            return None
        return self.const(out) if math.isfinite(out) else None

    def select(self, cond: int, a: int, b: int) -> int:
        """``a`` where ``cond`` is nonzero, else ``b`` (only the chosen side is evaluated)."""
        c = self.value(cond)
        if c is not None:
            return a if c != 0 else b
        if a == b:
            return a
        na, nb = self.nodes[a], self.nodes[b]
        if na.op == "select" and na.args[0] == cond:  # decided already
            return self.select(cond, na.args[1], b)
        if nb.op == "select" and nb.args[0] == cond:
            return self.select(cond, a, nb.args[2])
        return self._add(Node("select", (cond, a, b), boolean=na.boolean and nb.boolean))

    def _merge_selects(self, p: int, q: int) -> int | None:
        """``ifz(c, a) + ifz(!c, b)`` -> ``select(c, a, b)`` (casadi's if_else)."""
        np_, nq = self.nodes[p], self.nodes[q]
        if np_.op != "select" or nq.op != "select":
            return None
        (c, a, za), (d, b, zb) = np_.args, nq.args
        if self.value(za) != 0.0 or self.value(zb) != 0.0:
            return None
        nc, nd = self.nodes[c], self.nodes[d]
        if nd.op == "not" and nd.args[0] == c:
            return self.select(c, a, b)
        if nc.op == "not" and nc.args[0] == d:
            return self.select(d, b, a)
        return None

    # ------------------------------------------------------------------ casadi
    def from_casadi(self, fun: ca.Function, args: Sequence[Sequence[int]]) -> list[list[int]]:
        """Read an SX function's instructions; ``args[k]`` are the nodes of its input k.

        Returns the nodes of each (dense) output, element by element.
        """
        if not fun.is_a("SXFunction"):
            raise GraphError("only SX functions can be read")
        for k in range(fun.n_in()):
            if not fun.sparsity_in(k).is_dense() or fun.nnz_in(k) != len(args[k]):
                raise GraphError(f"input {k} must be dense with {fun.nnz_in(k)} elements")
        outs = []
        for k in range(fun.n_out()):
            if not fun.sparsity_out(k).is_dense():
                raise GraphError(f"output {k} must be dense (use casadi.densify)")
            outs.append([self.const(0.0)] * fun.nnz_out(k))
        slots: dict[int, int] = {}
        for k in range(fun.n_instructions()):
            op = fun.instruction_id(k)
            ins = list(fun.instruction_input(k))
            res = list(fun.instruction_output(k))
            if op == ca.OP_CONST:
                slots[res[0]] = self.const(fun.instruction_constant(k))
            elif op == ca.OP_INPUT:
                slots[res[0]] = args[ins[0]][ins[1]]
            elif op == ca.OP_OUTPUT:
                outs[res[0]][res[1]] = slots[ins[0]]
            elif op == ca.OP_IF_ELSE_ZERO:
                slots[res[0]] = self.select(slots[ins[0]], slots[ins[1]], self.const(0.0))
            elif op in UNARY:
                slots[res[0]] = self.op(UNARY[op], slots[ins[0]])
            elif op in BINARY:
                slots[res[0]] = self.op(BINARY[op], slots[ins[0]], slots[ins[1]])
            else:
                raise GraphError(f"casadi operation {op} has no printer")
        return outs

    # ------------------------------------------------------------------ AD
    def _sum(self, a: int | None, b: int | None) -> int | None:
        if a is None:
            return b
        if b is None:
            return a
        return self.op("add", a, b)

    def _times(self, a: int, d: int | None) -> int | None:
        """a * d with d = None meaning 0 and constant 1 folded."""
        if d is None:
            return None
        if self.value(a) == 1.0:
            return d
        if self.value(d) == 1.0:
            return a
        return self.op("mul", a, d)

    def _or_zero(self, d: int | None) -> int:
        return self.const(0.0) if d is None else d

    def _scaled(self, k: float, d: int | None) -> int | None:
        return self._times(self.const(k), d)

    def derivative(self, outputs: Sequence[int], seed: int) -> list[int]:
        """Forward-mode derivatives of ``outputs`` with respect to node ``seed``.

        Every node depending on ``seed`` is differentiated through it only (a seed that is
        an intermediate node is treated as independent).
        """
        top = max(outputs, default=-1)
        d: dict[int, int | None] = {seed: self.const(1.0)}
        for i in range(seed + 1, top + 1):
            node = self.nodes[i]
            if node.op in ("const", "input") or node.op in _FLAT:
                continue
            da = [d.get(j) for j in node.args]
            if all(v is None for v in da):
                continue
            d[i] = self._rule(i, node, da)
        zero = self.const(0.0)
        return [v if (v := d.get(i)) is not None else zero for i in outputs]

    # long: a table, one derivative rule per operation, read top to bottom
    def _rule(self, i: int, node: Node, da: list[int | None]) -> int | None:
        op, args, S, T = node.op, node.args, self._sum, self._times
        a = args[0]
        b = args[1] if len(args) > 1 else None
        o = self.op
        if op == "select":
            return self.select(args[0], self._or_zero(da[1]), self._or_zero(da[2]))
        if op == "add":
            return S(da[0], da[1])
        if op == "sub":
            return S(da[0], self._scaled(-1.0, da[1]))
        if op == "neg":
            return self._scaled(-1.0, da[0])
        if op == "mul":
            return S(T(b, da[0]), T(a, da[1]))
        if op == "div":  # (da - v db) / b
            num = S(da[0], self._scaled(-1.0, T(i, da[1])))
            return None if num is None else o("div", num, b)
        if op == "twice":
            return self._scaled(2.0, da[0])
        if op == "sq":
            return T(o("twice", a), da[0])
        if op == "inv":
            return T(o("neg", o("sq", i)), da[0])
        if op == "sqrt":
            return o("div", da[0], o("twice", i))
        if op == "exp":
            return T(i, da[0])
        if op == "expm1":
            return T(o("add", i, self.const(1.0)), da[0])
        if op == "log":
            return o("div", da[0], a)
        if op == "log1p":
            return o("div", da[0], o("add", self.const(1.0), a))
        if op == "hypot":  # (a da + b db) / v
            num = S(T(a, da[0]), T(b, da[1]))
            return o("div", num, i)
        if op == "pow":
            term = None
            if da[0] is not None:  # b a^(b-1) da
                term = T(o("mul", b, o("pow", a, o("sub", b, self.const(1.0)))), da[0])
            if da[1] is not None:  # v log(a) db
                term = S(term, T(o("mul", i, o("log", a)), da[1]))
            return term
        if op in ("fmin", "fmax"):
            cond = o("le", a, b) if op == "fmin" else o("le", b, a)
            return self.select(cond, self._or_zero(da[0]), self._or_zero(da[1]))
        if op == "fabs":
            return T(o("sign", a), da[0])
        if op == "copysign":  # sign(v/a) da, with a = 0 giving 0
            return T(o("mul", o("sign", a), o("sign", b)), da[0])
        if op == "erf":
            k = self.const(2.0 / math.sqrt(math.pi))
            return T(o("mul", k, o("exp", o("neg", o("sq", a)))), da[0])
        if op in ("sin", "cos", "tan", "sinh", "cosh", "tanh"):
            return T(self._trig(op, a, i), da[0])
        if op in ("asin", "acos", "atan", "asinh", "acosh", "atanh"):
            return T(self._arc(op, a), da[0])
        if op == "atan2":  # (b da - a db) / (a^2 + b^2)
            num = S(T(b, da[0]), self._scaled(-1.0, T(a, da[1])))
            return o("div", num, o("add", o("sq", a), o("sq", b)))
        if op in ("fmod", "remainder"):  # a - n b: da - n db with n = (a - v) / b
            n = o("div", o("sub", a, i), b)
            return S(da[0], self._scaled(-1.0, T(n, da[1])))
        raise GraphError(f"no derivative rule for {op!r}")

    def _trig(self, op: str, a: int, v: int) -> int:
        o, one = self.op, self.const(1.0)
        return {
            "sin": lambda: o("cos", a),
            "cos": lambda: o("neg", o("sin", a)),
            "tan": lambda: o("add", one, o("sq", v)),
            "sinh": lambda: o("cosh", a),
            "cosh": lambda: o("sinh", a),
            "tanh": lambda: o("sub", one, o("sq", v)),
        }[op]()

    def _arc(self, op: str, a: int) -> int:
        o, one = self.op, self.const(1.0)
        return {
            "asin": lambda: o("inv", o("sqrt", o("sub", one, o("sq", a)))),
            "acos": lambda: o("neg", o("inv", o("sqrt", o("sub", one, o("sq", a))))),
            "atan": lambda: o("inv", o("add", one, o("sq", a))),
            "asinh": lambda: o("inv", o("sqrt", o("add", o("sq", a), one))),
            "acosh": lambda: o("inv", o("sqrt", o("sub", o("sq", a), one))),
            "atanh": lambda: o("inv", o("sub", one, o("sq", a))),
        }[op]()

    def program(self, outputs: Sequence[int], n_inputs: int) -> Program:
        """Freeze and schedule the DAG for ``outputs`` (a function of ``n_inputs`` inputs)."""
        return schedule(self.nodes, list(outputs), n_inputs)


def _needs(nodes: Sequence[Node], outputs: Sequence[int]) -> dict[int, frozenset]:
    """Guard of every reachable node: the branch literals common to all its uses."""
    guard: dict[int, frozenset] = {}

    def need(i: int, g: frozenset) -> None:
        if nodes[i].op in ("const", "input"):
            return
        guard[i] = guard[i] & g if i in guard else g

    for i in outputs:
        need(i, frozenset())
    for i in range(len(nodes) - 1, -1, -1):
        if i not in guard:
            continue
        g, node = guard[i], nodes[i]
        if node.op != "select":
            for j in node.args:
                need(j, g)
            continue
        c, a, b = node.args
        if (c, True) in g:  # decided by an enclosing branch
            need(a, g)
        elif (c, False) in g:
            need(b, g)
        else:
            need(c, g)
            need(a, g | {(c, True)})
            need(b, g | {(c, False)})
    return guard


def _order(nodes: Sequence[Node], guard: dict[int, Context]) -> tuple[int, ...]:
    """Topological order (operands and guard conditions first), clustered by guard."""
    deps: dict[int, set[int]] = {}
    for i, g in guard.items():
        d = {j for j in nodes[i].args if j in guard} | {c for c, _ in g if c in guard}
        deps[i] = d
    users: dict[int, list[int]] = {i: [] for i in guard}
    for i, d in deps.items():
        for j in d:
            users[j].append(i)
    waiting = {i: len(d) for i, d in deps.items()}
    ready: dict[Context, list[int]] = {}
    for i, k in waiting.items():
        if k == 0:
            ready.setdefault(guard[i], []).append(i)
    order: list[int] = []
    current: Context = ()
    while ready:
        # stay in the current block, else go deeper into it, else to the closest block
        # (shallow first), then the oldest statement
        key = max(
            ready,
            key=lambda g: (
                g == current,
                g[: len(current)] == current,
                len(_lca(g, current)),
                -len(g),
                -min(ready[g]),
            ),
        )
        bucket = ready[key]
        bucket.sort()
        i = bucket.pop(0)
        if not bucket:
            del ready[key]
        order.append(i)
        current = guard[i]
        for u in users[i]:
            waiting[u] -= 1
            if waiting[u] == 0:
                ready.setdefault(guard[u], []).append(u)
    if len(order) != len(guard):
        raise GraphError("internal: the schedule has a cycle")
    return tuple(order)


def _lca(p: Context, q: Context) -> Context:
    k = 0
    while k < min(len(p), len(q)) and p[k] == q[k]:
        k += 1
    return p[:k]


def schedule(nodes: Sequence[Node], outputs: Sequence[int], n_inputs: int) -> Program:
    """Guard and order every node reachable from ``outputs`` (module docstring)."""
    needs = _needs(nodes, outputs)
    # outer branches first: a condition ranks by the last (outermost) select testing it
    rank: dict[int, int] = {}
    for i in needs:
        if nodes[i].op == "select":
            rank[nodes[i].args[0]] = max(rank.get(nodes[i].args[0], -1), i)
    guard = {i: tuple(sorted(g, key=lambda t: (-rank.get(t[0], -1), t))) for i, g in needs.items()}
    return Program(tuple(nodes), tuple(outputs), n_inputs, guard, _order(nodes, guard))

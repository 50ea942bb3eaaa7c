"""Expressions that YAML split at a comma inside a call (``[k*atan2(a, b), 0]``).

In a YAML flow collection (``[...]`` or ``{...}``) a comma separates the entries, even
inside parentheses: ``control: [k*atan2(a, b), 0]`` is legal YAML with the three entries
``k*atan2(a``, ``b)`` and ``0``. Every list of scalars in a problem file holds names or
expressions, and neither can have unbalanced parentheses or brackets, so an entry that
opens more than it closes, followed by plain entries that close it, is such a split: the
loader refuses it with the expression rejoined and quoted (``["k*atan2(a, b)", 0]``).

In a flow mapping (``{name: disc, h: atan2(x, y)}``) the split leaves the value
``atan2(x`` followed by the key ``y)`` with no value; that is detected the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

__all__ = ["Split", "flow_splits"]

Path = tuple[str | int, ...]


@dataclass(frozen=True)
class Split:
    """One expression split by YAML: where it starts, as written, and the fix."""

    path: Path  # the first piece's field path
    line: int  # 1-based
    text: str  # the expression as written in the file (the pieces rejoined)
    pieces: int  # how many entries YAML made of it
    suggestion: str  # the collection with the expression quoted

    def message(self, field: str) -> str:
        return (
            f"the expression {self.text} was split by YAML at a comma into {self.pieces} "
            f"entries (in a flow list [...] or mapping {{...}} every comma separates "
            f"entries, even inside parentheses): the expression must be quoted, e.g. "
            f"{field}{self.suggestion}"
        )


def _balance(text: str) -> int:
    """Opening minus closing parentheses and brackets."""
    return sum(text.count(c) for c in "([") - sum(text.count(c) for c in ")]")


def _plain(node: Node) -> bool:
    return isinstance(node, ScalarNode) and node.style is None


def _source(first: Node, last: Node, fallback: str) -> str:
    """The file's text from ``first`` to ``last`` (the pieces as written)."""
    buffer = getattr(first.start_mark, "buffer", None)
    if isinstance(buffer, str):
        return buffer[first.start_mark.index : last.end_mark.index]
    return fallback


def _closing(pieces: list[str]) -> int | None:
    """How many pieces, from the first (which opens), rejoin to a balanced text; None if none."""
    depth = 0
    for count, piece in enumerate(pieces, 1):
        depth += _balance(piece)
        if depth <= 0:
            return count if depth == 0 and count > 1 else None
    return None


def _quoted(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _render(node: Node) -> str:
    if isinstance(node, ScalarNode):
        return node.value if node.style is None else _quoted(node.value)
    if isinstance(node, SequenceNode):
        return "[" + ", ".join(_render(item) for item in node.value) + "]"
    return "{...}"


def _sequence_split(node: SequenceNode, path: Path) -> Split | None:
    items = node.value
    for i, item in enumerate(items):
        if not _plain(item) or _balance(item.value) <= 0:
            continue
        plain = []
        for n in items[i:]:
            if not _plain(n):
                break
            plain.append(n.value)
        count = _closing(plain)
        if count is None:
            continue
        last = items[i + count - 1]
        text = _source(item, last, ", ".join(plain[:count]))
        shown = [_render(n) for n in items[:i]] + [_quoted(text)]
        shown += [_render(n) for n in items[i + count :]]
        return Split(
            path + (i,), item.start_mark.line + 1, text, count, "[" + ", ".join(shown) + "]"
        )
    return None


def _mapping_split(node: MappingNode, path: Path) -> Split | None:
    entries = node.value
    for i, (key, value) in enumerate(entries):
        if not (_plain(key) and _plain(value)) or _balance(value.value) <= 0:
            continue
        # the pieces after the value are keys without a value (``y)`` in ``h: atan2(x, y)``)
        pieces = [value.value]
        for k, v in entries[i + 1 :]:
            if not (_plain(k) and _plain(v) and v.value == ""):
                break
            pieces.append(k.value)
        count = _closing(pieces)
        if count is None:
            continue
        text = _source(value, entries[i + count - 1][0], ", ".join(pieces[:count]))
        shown = [f"{_render(k)}: {_render(v)}" for k, v in entries[:i]]
        shown.append(f"{key.value}: {_quoted(text)}")
        shown += [f"{_render(k)}: {_render(v)}" for k, v in entries[i + count :]]
        line = value.start_mark.line + 1
        return Split(path + (key.value,), line, text, count, "{" + ", ".join(shown) + "}")
    return None


def flow_splits(node: Node, path: Path = ()) -> list[Split]:
    """Every split expression in the flow collections under ``node``, in file order."""
    found: list[Split] = []
    if isinstance(node, SequenceNode):
        if node.flow_style:
            split = _sequence_split(node, path)
            found += [split] if split is not None else []
        for i, item in enumerate(node.value):
            found += flow_splits(item, path + (i,))
    elif isinstance(node, MappingNode):
        if node.flow_style:
            split = _mapping_split(node, path)
            found += [split] if split is not None else []
        for key, value in node.value:
            if isinstance(key, ScalarNode):
                found += flow_splits(value, path + (key.value,))
    return found

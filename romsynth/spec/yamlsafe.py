"""A strict YAML reader for problem files.

The file is composed into YAML nodes by PyYAML's safe composer and then walked by
this module; PyYAML's constructors never run. The rules:

- every scalar is read as *text* (no implicit typing at all), so ``on``, ``no`` and
  ``y`` stay names, ``1e-6`` and ``010`` reach romsynth's own expression parser,
  which reads ``1e-6`` as the exact rational 1/1000000 and refuses ``010`` (YAML 1.1
  would read it as octal 8) with a message;
- anchors, aliases and explicit tags (``!!python/object`` and friends) are errors;
- duplicate keys are errors, keys must be plain scalars;
- one document per file, a size cap and a nesting cap;
- an expression that YAML split at a comma inside a call (``[k*atan2(a, b), 0]`` is the
  three entries ``k*atan2(a``, ``b)``, ``0``) is refused with the expression quoted
  (:mod:`romsynth.spec.flowsplit`).

The result is a tree of ``str``, ``list`` and ``dict`` plus a map from field paths to
line numbers, used to point error messages at the right line.
"""

from __future__ import annotations

from dataclasses import dataclass

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from romsynth.core.errors import ProblemError

__all__ = ["LoadedYaml", "load_yaml_text", "MAX_FILE_BYTES", "MAX_NESTING"]

MAX_FILE_BYTES = 1_000_000
MAX_NESTING = 32

Path = tuple[str | int, ...]


def format_path(path: Path) -> str:
    """Render ``("safety", "constraints", 0, "h")`` as ``safety.constraints[0].h``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


@dataclass(frozen=True)
class LoadedYaml:
    """The plain tree of a problem file and where each field starts."""

    data: object
    lines: dict[Path, int]

    def line_of(self, path: Path) -> int | None:
        """Line of the field at ``path`` or of its closest enclosing field."""
        path = tuple(path)
        while True:
            if path in self.lines:
                return self.lines[path]
            if not path:
                return None
            path = path[:-1]


def _reader_refusal(exc, text: str, file: str) -> ProblemError:
    """A control character (NUL, ...) refused by PyYAML's reader, with its line."""
    position = getattr(exc, "position", None)
    line = text.count("\n", 0, position) + 1 if isinstance(position, int) else None
    code = getattr(exc, "character", None)
    what = f"U+{code:04X}" if isinstance(code, int) else "a character"
    return ProblemError(
        f"not valid YAML: unacceptable character {what}: control characters are not allowed",
        "",
        file,
        line,
    )


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader without implicit resolvers, refusing anchors, aliases and tags."""

    yaml_implicit_resolvers: dict = {}

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):  # noqa: ANN001 - PyYAML's signature
        event = self.peek_event()
        mark = event.start_mark
        if isinstance(event, yaml.AliasEvent):
            raise _YamlRefusal("YAML aliases (*name) are not allowed in problem files", mark)
        anchor = getattr(event, "anchor", None)
        if anchor is not None:
            raise _YamlRefusal(f"YAML anchors (&{anchor}) are not allowed in problem files", mark)
        tag = getattr(event, "tag", None)
        if tag is not None and tag != "!":
            raise _YamlRefusal(f"YAML tags ({tag}) are not allowed in problem files", mark)
        self._depth += 1
        if self._depth > MAX_NESTING:
            raise _YamlRefusal(f"nesting deeper than {MAX_NESTING} levels", mark)
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


class _YamlRefusal(Exception):
    def __init__(self, message: str, mark) -> None:  # noqa: ANN001
        super().__init__(message)
        self.message = message
        self.mark = mark


def load_yaml_text(text: str, file: str) -> LoadedYaml:
    """Parse problem-file text into a plain tree.

    Parameters
    ----------
    text
        The file's content.
    file
        The file name, for error messages.

    Raises
    ------
    ProblemError
        For any YAML syntax error or refused construct, with the line.
    """
    if len(text.encode("utf-8", errors="replace")) > MAX_FILE_BYTES:
        raise ProblemError(f"file larger than {MAX_FILE_BYTES} bytes", "", file)
    try:
        loader = _StrictLoader(text)  # PyYAML's reader refuses control characters here
    except yaml.reader.ReaderError as exc:
        raise _reader_refusal(exc, text, file) from None
    try:
        node = loader.get_single_node()
    except _YamlRefusal as exc:
        raise ProblemError(exc.message, "", file, exc.mark.line + 1) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc)
        raise ProblemError(f"not valid YAML: {problem}", "", file, line) from None
    except RecursionError:
        raise ProblemError("YAML nesting too deep", "", file) from None
    finally:
        loader.dispose()
    if node is None:
        raise ProblemError("the file is empty: expected a mapping of problem fields", "", file)
    _refuse_split(node, file)
    lines: dict[Path, int] = {}
    data = _walk(node, (), lines, file)
    return LoadedYaml(data, lines)


def _refuse_split(node: Node, file: str) -> None:
    """An expression YAML split at a comma in a flow list or mapping: say to quote it."""
    from romsynth.spec.flowsplit import flow_splits

    splits = flow_splits(node)
    if not splits:
        return
    split = splits[0]
    parent = split.path[:-1]  # the flow list (a flow mapping is shown alone)
    in_list = split.suggestion.startswith("[")
    key = parent[-1] if in_list and parent and isinstance(parent[-1], str) else None
    field = f"{key}: " if key is not None else ""
    raise ProblemError(split.message(field), format_path(split.path), file, split.line)


def _walk(node: Node, path: Path, lines: dict[Path, int], file: str) -> object:
    lines[path] = node.start_mark.line + 1
    if isinstance(node, ScalarNode):
        return node.value
    if isinstance(node, SequenceNode):
        return [_walk(item, path + (i,), lines, file) for i, item in enumerate(node.value)]
    if isinstance(node, MappingNode):
        return _walk_mapping(node, path, lines, file)
    raise ProblemError("unsupported YAML node", format_path(path), file, lines[path])


def _walk_mapping(node: MappingNode, path: Path, lines: dict[Path, int], file: str) -> dict:
    out: dict[str, object] = {}
    for key_node, value_node in node.value:
        line = key_node.start_mark.line + 1
        if not isinstance(key_node, ScalarNode):
            raise ProblemError("mapping keys must be plain names", format_path(path), file, line)
        key = key_node.value
        if key in out:
            raise ProblemError(
                f"duplicate key '{key}' (first given on line {lines[path + (key,)]})",
                format_path(path),
                file,
                line,
            )
        lines[path + (key,)] = line
        out[key] = _walk(value_node, path + (key,), lines, file)
        lines[path + (key,)] = line
    return out

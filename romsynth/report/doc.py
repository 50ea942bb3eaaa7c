"""The report as a list of blocks, rendered twice (HTML and Markdown) from the same content.

A block is one of :class:`Heading`, :class:`Paragraph`, :class:`Equation`, :class:`Table`,
:class:`Figure`, :class:`Preformatted`, :class:`Box` or :class:`Details`. Inline text is a
tuple of segments: a ``str`` (prose) or :class:`Code` (monospace, for formulas in plain
text and identifiers).
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = [
    "Code",
    "Inline",
    "Heading",
    "Paragraph",
    "Equation",
    "Table",
    "Figure",
    "Preformatted",
    "Box",
    "Details",
    "Block",
    "para",
]


@dataclass(frozen=True)
class Code:
    """Monospace inline text (an identifier or a formula in plain text)."""

    text: str


Inline = tuple[str | Code, ...]


@dataclass(frozen=True)
class Heading:
    """A section heading; ``anchor`` is its HTML id."""

    level: int
    text: str
    anchor: str = ""


@dataclass(frozen=True)
class Paragraph:
    """A paragraph; ``kind`` is ``""``, ``note`` (a remark) or ``warning``."""

    parts: Inline
    kind: str = ""


@dataclass(frozen=True)
class Equation:
    """A displayed equation: MathML (without the ``<math>`` wrapper) and its plain text.

    ``large`` equations are folded (HTML ``<details>``) so that the page stays readable.
    """

    mathml: str
    text: str
    large: bool = False


@dataclass(frozen=True)
class Table:
    """A table of plain-text cells; the columns in ``code`` are set in monospace."""

    headers: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    code: frozenset[int] = frozenset()
    caption: str = ""


@dataclass(frozen=True)
class Figure:
    """A figure: the PNG bytes, or None with the reason it is not drawn (``missing``).

    ``omitted`` marks a figure left out on purpose because it would carry no information
    (a constant series, a sweep of zeros): ``missing`` then says why, in one sentence.
    """

    name: str
    title: str
    caption: str
    png: bytes | None = None
    missing: str = ""
    omitted: bool = False


@dataclass(frozen=True)
class Preformatted:
    """Verbatim text (a source file, a long expression)."""

    text: str
    language: str = "text"


@dataclass(frozen=True)
class Box:
    """The verdict box: a status (``certified``, ...) and its content."""

    status: str
    title: str
    blocks: tuple[Block, ...] = field(default_factory=tuple)


@dataclass(frozen=True)
class Details:
    """Content folded under a one-line summary (HTML ``<details>``)."""

    summary: str
    blocks: tuple[Block, ...]


Block = Heading | Paragraph | Equation | Table | Figure | Preformatted | Box | Details


def para(*parts: str | Code, kind: str = "") -> Paragraph:
    """A paragraph from its segments."""
    return Paragraph(tuple(parts), kind)

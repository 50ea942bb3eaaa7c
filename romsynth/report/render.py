"""Render the blocks as one self-contained HTML page and as Markdown.

HTML: figures are embedded as base64 PNG, math is inline MathML, the style sheet is inline;
nothing is loaded from anywhere (no script, no link, no remote font). Markdown: the same
content, figures as files under ``figures/``, math as plain text.
"""

from __future__ import annotations

import base64
import re
from html import escape

from romsynth.report.doc import (
    Block,
    Box,
    Code,
    Details,
    Equation,
    Figure,
    Heading,
    Inline,
    Paragraph,
    Preformatted,
    Table,
)

__all__ = ["render_html", "render_markdown", "CSS"]

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0;
       color: #1b1b1b; background: #fff; line-height: 1.45; }
main { max-width: 74rem; margin: 0 auto; padding: 1rem 1.5rem 4rem; }
h1 { font-size: 1.5rem; } h2 { font-size: 1.25rem; margin-top: 2rem;
     border-bottom: 1px solid #ddd; } h3 { font-size: 1.05rem; margin-top: 1.4rem; }
code, pre { font-family: ui-monospace, "SFMono-Regular", Menlo, Consolas, monospace;
            font-size: 0.88em; }
pre { background: #f6f8fa; padding: 0.6rem; overflow-x: auto; white-space: pre-wrap; }
table { border-collapse: collapse; margin: 0.6rem 0; font-size: 0.88rem; }
th, td { border: 1px solid #d0d7de; padding: 0.25rem 0.45rem; vertical-align: top;
         text-align: left; }
td { overflow-wrap: anywhere; max-width: 34rem; } th { background: #f6f8fa; }
caption { caption-side: top; text-align: left; font-weight: 600; }
.verdict { border: 3px solid #888; border-radius: 6px; padding: 0.2rem 1rem 0.6rem;
           margin: 1rem 0; }
.verdict h2 { border: none; margin-top: 0.6rem; }
.status-certified { border-color: #1a7f37; background: #f0fff4; }
.status-empirical { border-color: #bf8700; background: #fff8e1; }
.status-not_certified { border-color: #cf222e; background: #fff5f5; }
.status-refuted { border-color: #82071e; background: #ffebe9; }
.note { color: #444; } .warning { color: #82071e; font-weight: 600; }
.eq { overflow-x: auto; margin: 0.4rem 0; }
figure { margin: 1rem 0; } figure img { max-width: 100%; height: auto; }
figcaption { font-size: 0.9rem; color: #333; }
figure.missing { border: 1px dashed #999; padding: 0.4rem 0.8rem; }
nav ul { columns: 3; } details { margin: 0.4rem 0; }
"""


# ------------------------------------------------------------------------------ HTML
def _inline_html(parts: Inline) -> str:
    return "".join(
        f"<code>{escape(p.text)}</code>" if isinstance(p, Code) else escape(p) for p in parts
    )


def _table_html(t: Table) -> str:
    head = "".join(f"<th>{escape(h)}</th>" for h in t.headers)
    rows = []
    for row in t.rows:
        texts = [escape(str(c)) for c in row]
        cells = "".join(
            f"<td><code>{c}</code></td>" if i in t.code else f"<td>{c}</td>"
            for i, c in enumerate(texts)
        )
        rows.append(f"<tr>{cells}</tr>")
    caption = f"<caption>{escape(t.caption)}</caption>" if t.caption else ""
    return f"<table>{caption}<thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


def _equation_html(e: Equation) -> str:
    math = f'<div class="eq"><math display="block">{e.mathml}</math></div>'
    if not e.large:
        return math
    label = escape(e.text.split(" = ", 1)[0])
    return f"<details><summary>{label} = ... (a large expression: show)</summary>{math}</details>"


def _figure_html(f: Figure, number: int) -> str:
    head = f"<b>Figure {number}. {escape(f.title)}.</b>"
    if f.png is None:
        why = "Left out" if f.omitted else "Not drawn"
        return (
            f'<figure class="missing" id="fig-{f.name}"><p>{head} {why}: '
            f"{escape(f.missing)}.</p></figure>"
        )
    data = base64.b64encode(f.png).decode("ascii")
    return (
        f'<figure id="fig-{f.name}"><img src="data:image/png;base64,{data}" '
        f'alt="{escape(f.title)}"><figcaption>{head} {escape(f.caption)}</figcaption></figure>'
    )


class _Counter:
    def __init__(self) -> None:
        self.n = 0

    def next(self) -> int:
        self.n += 1
        return self.n


def _block_html(block: Block, figs: _Counter) -> str:
    if isinstance(block, Heading):
        anchor = f' id="{escape(block.anchor)}"' if block.anchor else ""
        return f"<h{block.level}{anchor}>{escape(block.text)}</h{block.level}>"
    if isinstance(block, Paragraph):
        cls = f' class="{block.kind}"' if block.kind else ""
        return f"<p{cls}>{_inline_html(block.parts)}</p>"
    if isinstance(block, Equation):
        return _equation_html(block)
    if isinstance(block, Table):
        return _table_html(block)
    if isinstance(block, Figure):
        return _figure_html(block, figs.next())
    if isinstance(block, Preformatted):
        return f"<pre><code>{escape(block.text)}</code></pre>"
    if isinstance(block, Box):
        inner = "\n".join(_block_html(b, figs) for b in block.blocks)
        return (
            f'<section class="verdict status-{escape(block.status)}" id="verdict">'
            f"<h2>{escape(block.title)}</h2>\n{inner}\n</section>"
        )
    if isinstance(block, Details):
        inner = "\n".join(_block_html(b, figs) for b in block.blocks)
        return f"<details><summary>{escape(block.summary)}</summary>\n{inner}\n</details>"
    raise TypeError(f"unknown block {type(block).__name__}")


def _nav(sections: tuple[tuple[str, str], ...]) -> str:
    items = "".join(f'<li><a href="#{a}">{escape(t)}</a></li>' for a, t in sections)
    return f"<nav><ul>{items}</ul></nav>"


def render_html(title: str, blocks: tuple[Block, ...], sections) -> str:
    """One self-contained HTML page."""
    figs = _Counter()
    body = "\n".join(_block_html(b, figs) for b in blocks[:1])
    body += "\n" + _nav(sections) + "\n"
    body += "\n".join(_block_html(b, figs) for b in blocks[1:])
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{escape(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n"
        f"{body}\n</main>\n</body>\n</html>\n"
    )


# ------------------------------------------------------------------------------ Markdown
# Only what Markdown could read as markup is escaped, so that the source stays readable:
# an underscore or star that could open or close emphasis, a '<' that could open a tag, a
# ']' that could close a link, backslashes and backticks.
_EMPHASIS = re.compile(r"(?<![\w\\])[_*]|[_*](?![\w\s])|[_*](?=$)|(?<=\S)\*(?=\S)")
_TAG = re.compile(r"<(?=[A-Za-z/!?])")
_LINK = re.compile(r"\](?=[(\[:])")


def _escape_md(text: str) -> str:
    text = text.replace("\\", "\\\\").replace("`", "\\`")
    text = _EMPHASIS.sub(lambda m: "\\" + m.group(0), text)
    text = _TAG.sub("&lt;", text)
    return _LINK.sub("\\]", text)


def _code_md(text: str) -> str:
    run = max((len(m) for m in re.findall(r"`+", text)), default=0)
    fence = "`" * (run + 1)
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return f"{fence}{pad}{text}{pad}{fence}"


def _inline_md(parts: Inline) -> str:
    return "".join(_code_md(p.text) if isinstance(p, Code) else _escape_md(p) for p in parts)


def _cell_md(text: str, code: bool) -> str:
    text = " ".join(text.split())
    cell = _code_md(text) if code and text else _escape_md(text)
    return cell.replace("|", "\\|")


def _table_md(t: Table) -> str:
    lines = [f"**{_escape_md(t.caption)}**", ""] if t.caption else []
    lines.append("| " + " | ".join(_escape_md(h) for h in t.headers) + " |")
    lines.append("|" + "|".join("---" for _ in t.headers) + "|")
    for row in t.rows:
        lines.append("| " + " | ".join(_cell_md(c, i in t.code) for i, c in enumerate(row)) + " |")
    return "\n".join(lines)


def _fence(text: str, language: str) -> str:
    run = max((len(m) for m in re.findall(r"`{3,}", text)), default=0)
    fence = "`" * max(3, run + 1)
    return f"{fence}{language}\n{text.rstrip()}\n{fence}"


def _figure_md(f: Figure, number: int) -> str:
    head = f"**Figure {number}. {_escape_md(f.title)}.**"
    if f.png is None:
        why = "Left out" if f.omitted else "Not drawn"
        return f"{head} {why}: {_escape_md(f.missing)}."
    return f"{head}\n\n![{_escape_md(f.title)}](figures/{f.name}.png)\n\n{_escape_md(f.caption)}"


def _block_md(block: Block, figs: _Counter) -> str:
    if isinstance(block, Heading):
        return "#" * block.level + " " + _escape_md(block.text)
    if isinstance(block, Paragraph):
        prefix = "> " if block.kind else ""
        return prefix + _inline_md(block.parts)
    if isinstance(block, Equation):
        return _fence(block.text, "text")
    if isinstance(block, Table):
        return _table_md(block)
    if isinstance(block, Figure):
        return _figure_md(block, figs.next())
    if isinstance(block, Preformatted):
        return _fence(block.text, block.language)
    if isinstance(block, Box):
        return f"## {_escape_md(block.title)}\n\n{_blocks_md(block.blocks, figs)}\n\n---"
    if isinstance(block, Details):
        inner = _blocks_md(block.blocks, figs)
        return f"<details><summary>{_escape_md(block.summary)}</summary>\n\n{inner}\n\n</details>"
    raise TypeError(f"unknown block {type(block).__name__}")


def _merge_equations(blocks) -> list[Block]:
    """Consecutive equations as one plain-text block (one fence in Markdown)."""
    out: list[Block] = []
    for block in blocks:
        if isinstance(block, Equation) and out and isinstance(out[-1], Equation):
            out[-1] = Equation("", out[-1].text + "\n" + block.text)
        else:
            out.append(block)
    return out


def _blocks_md(blocks, figs: _Counter) -> str:
    return "\n\n".join(_block_md(b, figs) for b in _merge_equations(blocks))


def render_markdown(title: str, blocks: tuple[Block, ...]) -> str:
    """The same content as Markdown (figures referenced as ``figures/<name>.png``)."""
    return _blocks_md(blocks, _Counter()) + "\n"

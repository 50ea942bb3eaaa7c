"""``write_report``: the review report of a certificate folder (HTML and Markdown)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from romsynth.certificate.digest import file_sha256
from romsynth.core.output import MANIFEST, OutputFolder, check_owned, update_manifest
from romsynth.report.document import build_document, iter_figures, sections_in
from romsynth.report.inputs import load_inputs
from romsynth.report.render import render_html, render_markdown

__all__ = ["ReportFiles", "write_report"]


@dataclass(frozen=True)
class ReportFiles:
    """What :func:`write_report` wrote.

    Attributes
    ----------
    html
        ``folder/report.html``: one self-contained page.
    markdown
        ``folder/report.md``: the same content, figures as files.
    figures
        ``folder/figures/<name>.png``, one per drawn figure.
    missing
        ``(name, reason)`` of every figure that could not be drawn (its data are absent).
    warnings
        What the report could not use (a problem file that is not the certificate's, data
        files that belong to another certificate).
    """

    html: Path
    markdown: Path
    figures: tuple[Path, ...]
    missing: tuple[tuple[str, str], ...]
    warnings: tuple[str, ...]


def _write_text(path: Path, text: str) -> None:
    staging = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    staging.write_text(text, encoding="utf-8")
    os.replace(staging, path)


def write_report(folder: str | Path, problem_path: str | Path | None = None) -> ReportFiles:
    """Write ``folder/report.html``, ``folder/report.md`` and ``folder/figures/``.

    Parameters
    ----------
    folder
        A certificate folder: ``certificate.json`` and optionally ``data/`` and ``code/``
        (the data contract is in :mod:`romsynth.report.inputs`).
    problem_path
        The problem file; default the certificate's ``problem_file`` (as given, else
        relative to the folder's ancestors). It is typeset only when its SHA-256 equals the
        certificate's ``problem_sha256``.

    Returns
    -------
    ReportFiles
        The paths written, the figures not drawn and the report's warnings.

    The output is deterministic: the same inputs give the same bytes (no timestamps other
    than those inside the certificate).

    A folder with a ``romsynth-manifest.json`` is written only while it is exactly its
    manifest (:class:`romsynth.core.output.FolderRefused` otherwise), and its manifest is
    updated for the files written; a folder without one (certify's staging folder, a
    folder assembled by hand) gets none.
    """
    folder = Path(folder)
    # a committed folder (it has romsynth's manifest) is written into only while romsynth
    # owns it, and its manifest is kept true; a folder being built (certify's staging
    # folder, whose commit writes the manifest) or assembled by hand has none
    owned = (folder / MANIFEST).is_file()
    if owned:
        check_owned(folder, str(folder), "write into")
    inputs = load_inputs(folder, problem_path)
    title, blocks = build_document(inputs)
    figures = iter_figures(blocks)
    drawn = [f for f in figures if f.png is not None]
    with OutputFolder(folder / "figures", root=folder, owned=owned) as out:
        for f in drawn:
            (out.path / f"{f.name}.png").write_bytes(f.png)
        out.commit()
    html, markdown = folder / "report.html", folder / "report.md"
    texts = {
        html: render_html(title, blocks, sections_in(blocks)),
        markdown: render_markdown(title, blocks),
    }
    if owned:
        check_owned(folder, str(folder), "write into")
    for path, text in texts.items():
        _write_text(path, text)
    if owned:
        update_manifest(folder, [p.name for p in texts], {p.name: file_sha256(p) for p in texts})
    return ReportFiles(
        html,
        markdown,
        tuple(folder / "figures" / f"{f.name}.png" for f in drawn),
        tuple((f.name, f.missing) for f in figures if f.png is None),
        inputs.warnings + ((inputs.problem.refusal,) if inputs.problem.refusal else ()),
    )

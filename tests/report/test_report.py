"""The review report (romsynth.report): one report per shipped problem's certificate
(the session fixture ``reports`` is in tests/report/conftest.py)."""

from __future__ import annotations

import dataclasses
import json
import re
import xml.etree.ElementTree as ET
from html.parser import HTMLParser

import numpy as np
import pytest

from romsynth.certificate.records import Quantity
from romsynth.report import write_report
from romsynth.report.figures import SWEEP_ZERO
from romsynth.report.inputs import NOMINAL_ARRAYS
from romsynth.spec import load_problem

from helpers import SHIPPED


# ------------------------------------------------------------------------------ helpers
class _Page(HTMLParser):
    """Collects tags with their attributes, table rows and the MathML fragments."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict[str, str]]] = []
        self.rows: list[list[str]] = []
        self._cell: list[str] | None = None
        self._row: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, {k: v or "" for k, v in attrs}))
        if tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None and self._row is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.rows.append(self._row)
            self._row = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _parse(html: str) -> _Page:
    page = _Page()
    page.feed(html)
    page.close()
    return page


# ------------------------------------------------------------------------------ every problem
@pytest.mark.parametrize("name", [p.stem for p in SHIPPED])
def test_report_for_every_shipped_problem(reports, name):
    folder, certificate, files, _ = reports[name]
    html = files.html.read_text(encoding="utf-8")
    page = _parse(html)
    assert html.startswith("<!DOCTYPE html>") and html.rstrip().endswith("</html>")
    assert any(tag == "section" and "verdict" in a.get("class", "") for tag, a in page.tags)
    assert certificate.status.replace("_", " ").upper() in html
    assert files.markdown.is_file()


@pytest.mark.parametrize("name", [p.stem for p in SHIPPED])
def test_every_constant_appears_with_its_value(reports, name):
    _, certificate, files, _ = reports[name]
    page = _parse(files.html.read_text(encoding="utf-8"))
    markdown = files.markdown.read_text(encoding="utf-8")
    for q in certificate.constants:
        printed = "-" if q.value is None else repr(float(q.value))
        assert [q.name, printed] in [row[:2] for row in page.rows], q.name
        assert f"| `{q.name}` | `{printed}` |" in markdown, q.name


@pytest.mark.parametrize("name", [p.stem for p in SHIPPED])
def test_every_condition_is_tabled(reports, name):
    _, certificate, files, _ = reports[name]
    page = _parse(files.html.read_text(encoding="utf-8"))
    states = {row[0]: row[1] for row in page.rows if len(row) == 8 and row[1] in ("holds", "FAILS")}
    for c in certificate.conditions:
        assert states[c.key] == ("holds" if c.holds else "FAILS")


@pytest.mark.parametrize("name", [p.stem for p in SHIPPED])
def test_figures_are_embedded(reports, name):
    _, _, files, _ = reports[name]
    html = files.html.read_text(encoding="utf-8")
    embedded = html.count('<img src="data:image/png;base64,') + html.count("<svg")
    assert embedded == len(files.figures) >= 1
    figures = [a for tag, a in _parse(html).tags if tag == "figure"]
    assert len(figures) == len(files.figures) + len(files.missing) == 7
    for name_, reason in files.missing:
        assert reason and f'id="fig-{name_}"' in html


@pytest.mark.parametrize("name", [p.stem for p in SHIPPED])
def test_no_external_resource(reports, name):
    _, _, files, _ = reports[name]
    html = files.html.read_text(encoding="utf-8")
    page = _parse(html)
    for tag, attrs in page.tags:
        assert tag not in ("script", "link", "iframe", "object", "embed", "base"), tag
        for key in ("src", "href", "srcset", "data", "action", "poster"):
            value = attrs.get(key, "")
            assert not re.match(r"\s*(https?:)?//", value), (tag, key, value)
        if tag == "img":
            assert attrs["src"].startswith("data:image/png;base64,")
        if tag == "a":
            assert attrs["href"].startswith("#")
    style = "".join(re.findall(r"<style>(.*?)</style>", html, flags=re.S))
    assert "@import" not in style and "url(" not in style and "@font-face" not in style


@pytest.mark.parametrize("name", [p.stem for p in SHIPPED])
def test_mathml_is_well_formed(reports, name):
    _, _, files, _ = reports[name]
    html = files.html.read_text(encoding="utf-8")
    fragments = re.findall(r"<math display=\"block\">.*?</math>", html, flags=re.S)
    assert fragments
    for fragment in fragments:
        ET.fromstring(fragment)  # raises on malformed markup


@pytest.mark.parametrize("name", [p.stem for p in SHIPPED])
def test_markdown_references_existing_figures(reports, name):
    folder, _, files, _ = reports[name]
    markdown = files.markdown.read_text(encoding="utf-8")
    linked = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", markdown)
    assert len(linked) == len(files.figures)
    for link in linked:
        assert (folder / link).is_file(), link
    assert sorted(folder / link for link in linked) == sorted(files.figures)


# ------------------------------------------------------------------------------ data contract
def test_double_integrator_draws_every_figure_from_its_data(reports):
    folder, certificate, files, _ = reports["double_integrator"]
    assert certificate.status == "certified"
    assert files.warnings == ()
    # gamma is 0 at every lambda on this problem (w vanishes): the sweep is left out
    assert files.missing == (("sweep", SWEEP_ZERO),)
    assert {p.stem for p in files.figures} == {
        "trajectory",
        "barrier",
        "lemma1",
        "frontier",
        "alpha_c",
        "alpha_runs",
    }
    with np.load(folder / "data" / "nominal.npz") as data:
        assert set(NOMINAL_ARRAYS) <= set(data.files)


def test_absent_data_says_no_simulation_data(reports):
    _, certificate, files, _ = reports["quadrotor"]
    assert certificate.status != "certified"
    html = files.html.read_text(encoding="utf-8")
    assert "no simulation data" in html
    missing = dict(files.missing)
    assert "barrier" in missing and "lemma1" in missing and "alpha_runs" in missing


def test_verdict_names_the_failing_conditions(reports):
    _, certificate, files, _ = reports["quadrotor"]
    page = _parse(files.html.read_text(encoding="utf-8"))
    failing = [c.key for c in certificate.conditions if not c.holds]
    assert failing
    change_rows = [row for row in page.rows if len(row) == 5]
    assert [row[0] for row in change_rows if row[1] == "fails"] == failing


def test_report_is_deterministic(reports):
    folder, _, files, path = reports["double_integrator"]
    before = (files.html.read_bytes(), files.markdown.read_bytes())
    pngs = {p.name: p.read_bytes() for p in files.figures}
    again = write_report(folder, problem_path=path)
    assert (again.html.read_bytes(), again.markdown.read_bytes()) == before
    assert {p.name: p.read_bytes() for p in again.figures} == pngs


def test_problem_file_with_another_hash_is_not_typeset(reports, tmp_path):
    folder, _, _, path = reports["double_integrator"]
    other = tmp_path / "edited.yaml"
    other.write_bytes(path.read_bytes() + b"# edited\n")
    copy = tmp_path / "report"
    copy.mkdir()
    (copy / "certificate.json").write_bytes((folder / "certificate.json").read_bytes())
    files = write_report(copy, problem_path=other)
    html = files.html.read_text(encoding="utf-8")
    assert "is not the certificate&#x27;s" in html or "is not the certificate's" in html
    assert "The problem file as read" not in html
    assert any("not the certificate" in w for w in files.warnings)


def test_stale_nominal_data_are_not_used(reports, tmp_path):
    folder, certificate, _, path = reports["double_integrator"]
    copy = tmp_path / "report"
    (copy / "data").mkdir(parents=True)
    (copy / "data" / "nominal.npz").write_bytes((folder / "data" / "nominal.npz").read_bytes())
    changed = tuple(
        dataclasses.replace(q, value=0.05) if q.name == "c" else q for q in certificate.constants
    )
    stale = dataclasses.replace(certificate, constants=changed)
    (copy / "certificate.json").write_text(stale.to_json())
    files = write_report(copy, problem_path=path)
    assert any("nominal.npz is not used" in w for w in files.warnings)
    assert "barrier" in dict(files.missing)
    assert (copy / "figures" / "trajectory.png").is_file()  # geometry with h = -c still drawn
    assert "0.05" in files.html.read_text(encoding="utf-8")


def test_code_folder_is_listed_and_checked(reports, tmp_path):
    folder, certificate, _, path = reports["double_integrator"]
    copy = tmp_path / "report"
    (copy / "code").mkdir(parents=True)
    (copy / "code" / "safety.c").write_text("int main(void) { return 0; }\n")
    raw = json.loads(certificate.to_json())
    raw["code"] = {  # a complete code record (the certificate reader is strict)
        "status": "verified",
        "compiled": True,
        "compiler_command": "gcc",
        "points": 1,
        "worst_error": {},
        "python_worst_error": {},
        "numpy_worst_error": {},
        "worst_point": {},
        "scale": {},
        "tolerance": 1e-12,
        "ok": True,
        "nan_free": True,
        "excluded_points": [],
        "excluded_kappa": [],
        "point_counts": {},
        "file_hashes": {"safety.c": "0" * 64},
        "reference": {
            "digits": 32,
            "method": "",
            "coefficient_gap": 0.0,
            "derivation_gap": 0.0,
            "constant_rounding": 0.0,
        },
        "seconds": 0.0,
        "reason": "",
        "label": "sampled",
        "saddle_points": [],
        "issf_margin_vs_rounding": {"checked": False, "reason": "none"},
    }
    (copy / "certificate.json").write_text(json.dumps(raw))
    files = write_report(copy, problem_path=path)
    rows = _parse(files.html.read_text(encoding="utf-8")).rows
    listed = next(row for row in rows if row[0] == "safety.c")
    assert listed[3] == "DIFFERS"  # the recorded hash is not the file's
    assert ["status", "verified"] in rows


def test_constant_without_value_is_printed_as_absent(reports, tmp_path):
    folder, certificate, _, path = reports["double_integrator"]
    assert certificate.constant("A0") is None  # (w = J_kappa d: no A0 on this problem)
    extra = Quantity("A0", None, "sampled", "no sound bound", lower=1.5)
    cert = dataclasses.replace(certificate, constants=certificate.constants + (extra,))
    copy = tmp_path / "report"
    copy.mkdir()
    (copy / "certificate.json").write_text(cert.to_json())
    files = write_report(copy, problem_path=path)
    rows = _parse(files.html.read_text(encoding="utf-8")).rows
    assert ["A0", "-"] in [row[:2] for row in rows]


def test_reads_what_certify_writes(reports, tmp_path):
    """The data contract against the writer certify uses
    (romsynth.validation.nominal.write_nominal)."""
    from romsynth.validation import nominal as artifacts

    folder, certificate, _, path = reports["double_integrator"]
    copy = tmp_path / "report"
    copy.mkdir()
    (copy / "certificate.json").write_bytes((folder / "certificate.json").read_bytes())
    assert artifacts.write_nominal(copy, load_problem(path), certificate, horizon=3.0)
    files = write_report(copy, problem_path=path)
    assert files.warnings == ()
    assert {"trajectory", "barrier", "lemma1"} <= {p.stem for p in files.figures}


def test_a_constant_no_module_owns_cannot_be_made() -> None:
    """Every constant's name is one of the registry (romsynth.certificate.constants)."""
    with pytest.raises(KeyError, match="'A9' is not a certificate constant"):
        Quantity("A9", None, "sampled", "no sound bound")


def _validation(runs: int, left: int) -> dict:
    return {
        "runs": runs, "horizon": 10.0, "worst_h_margin": 0.1, "worst_V_margin": 0.2,
        "worst_B_margin": 0.1, "violations": [], "left_workspace": left,
        "falsifier_evaluations": 0, "falsifier_worst": None, "seconds": 1.0,
        "skipped": None, "notes": [],
    }  # fmt: skip


@pytest.mark.parametrize(("runs", "left", "shown"), [(25, 22, True), (25, 0, False)])
def test_runs_that_left_the_workspace_are_on_the_first_screen(
    reports, tmp_path, runs, left, shown
) -> None:
    """The guarantee holds while pi(x) stays in Y: the verdict says how many runs left it."""
    _, certificate, _, path = reports["double_integrator"]
    cert = dataclasses.replace(certificate, validation=_validation(runs, left))
    assert cert.validation.left_workspace == left  # typed on construction
    copy = tmp_path / "report"
    copy.mkdir()
    (copy / "certificate.json").write_text(cert.to_json())
    files = write_report(copy, problem_path=path)
    html = files.html.read_text(encoding="utf-8")
    verdict = html[html.index("Verdict:") : html.index("</section>", html.index("Verdict:"))]
    sentence = f"{left} of {runs} simulated runs left the workspace Y"
    assert (sentence in verdict) is shown
    assert (sentence in files.markdown.read_text(encoding="utf-8")) is shown

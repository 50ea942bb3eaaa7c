"""The report's content, in order: verdict, assumptions, declared, derived, constants,
conditions, strength (when the certificate has it), figures, validation, generated code,
reproducibility."""

from __future__ import annotations

from romsynth.report import figures as F
from romsynth.report.assumptions import assumptions_section
from romsynth.report.declared import declared_section, derived_section
from romsynth.report.doc import Block, Box, Details, Figure, Heading, para
from romsynth.report.geometry import Scene, build_scene
from romsynth.report.inputs import ReportInputs
from romsynth.report.strength import strength_section
from romsynth.report.tables import (
    code_section,
    conditions_section,
    constants_section,
    reproducibility_section,
)
from romsynth.report.units import units_sentence
from romsynth.report.validation import validation_section
from romsynth.report.verdict import verdict_box

__all__ = ["build_document", "scene_of", "iter_figures", "sections_in", "SECTIONS"]

SECTIONS = (
    ("verdict", "Verdict"),
    ("assumptions", "Assumptions"),
    ("declared", "The problem as declared"),
    ("derived", "What was derived"),
    ("constants", "Constants"),
    ("conditions", "Conditions"),
    ("strength", "Strength"),
    ("figures", "Figures"),
    ("validation", "Validation"),
    ("code", "Generated code"),
    ("reproducibility", "Reproducibility"),
)


def scene_of(inputs: ReportInputs) -> Scene | str:
    """The planar scene, or why there is none."""
    view = inputs.problem
    if view.problem is None:
        return f"not drawn: {view.refusal}"
    return build_scene(view.problem, view.model)


def figures_section(inputs: ReportInputs) -> list[Block]:
    """Every figure, or the reason it is absent."""
    scene = scene_of(inputs)
    figures = [
        F.trajectory_figure(inputs, scene),
        F.barrier_figure(inputs),
        F.lemma1_figure(inputs),
        F.frontier_figure(inputs),
        F.sweep_figure(inputs),
        F.alpha_c_figure(inputs),
        F.alpha_runs_figure(inputs, scene),
    ]
    intro = para(
        "Trajectories come from the data files beside the certificate (data/nominal.npz "
        "and data/validation.npz written by certify, data/simulate*.{json,npz} written by "
        "romsynth simulate); the report simulates nothing. "
        + units_sentence(inputs.problem.problem)
    )
    return [Heading(2, "Figures", "figures"), intro, *figures]


def build_document(inputs: ReportInputs) -> tuple[str, tuple[Block, ...]]:
    """The title and the blocks of the report."""
    cert = inputs.certificate
    title = f"romsynth review report: {cert.problem} ({cert.status.replace('_', ' ')})"
    blocks: list[Block] = [
        Heading(1, title),
        verdict_box(inputs),
        *assumptions_section(inputs),
        *declared_section(inputs),
        *derived_section(inputs),
        *constants_section(inputs),
        *conditions_section(inputs),
        *strength_section(inputs),
        *figures_section(inputs),
        *validation_section(inputs),
        *code_section(inputs),
        *reproducibility_section(inputs),
    ]
    return title, tuple(blocks)


def iter_figures(blocks) -> list[Figure]:
    """Every figure among the blocks (inside boxes and folds too), in order."""
    out: list[Figure] = []
    for block in blocks:
        if isinstance(block, Figure):
            out.append(block)
        elif isinstance(block, Box | Details):
            out += iter_figures(block.blocks)
    return out


def sections_in(blocks) -> tuple[tuple[str, str], ...]:
    """The entries of :data:`SECTIONS` the blocks hold (an absent section has no link)."""
    anchors = {b.anchor for b in blocks if isinstance(b, Heading)} | {"verdict"}
    return tuple((a, t) for a, t in SECTIONS if a in anchors)

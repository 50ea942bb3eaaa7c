"""``DIR/data/validation.npz``: the validation runs in the ROM plane, for the report."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from romsynth import api
from romsynth.core.stage import CertifyOptions
from romsynth.report.inputs import VALIDATION_ARRAYS, load_inputs
from romsynth.spec.build import load_problem_text
from romsynth.validation.trajectories import (
    MAX_POINTS,
    RunTrace,
    save_traces,
    trace_of,
    write_validation,
)

from helpers.problems import double_integrator_text, edited

CONTROL = "  control: [-K*(vx - r1) + r1_ff, -K*(vy - r2) + r2_ff]"
SMALL = CertifyOptions(validation_starts=3, validation_horizon=3.0)


def certified_folder(tmp_path, sample_time: str | None):
    """The double integrator certified and validated by romsynth.certify (no code, no
    report), with ``interface.sample_time`` when given: (the result, the npz arrays)."""
    text = double_integrator_text()
    if sample_time is not None:
        text = edited(text, (CONTROL, f"{CONTROL}\n  sample_time: {sample_time}"))
    problem = load_problem_text(text, "di.yaml")
    result = api.certify(problem, tmp_path / "out", code=False, report=False, options=SMALL)
    assert result.certificate.status == "certified", result.certificate.summary
    with np.load(tmp_path / "out" / "data" / "validation.npz") as data:
        return result, {k: data[k] for k in data.files}


def test_the_file_has_the_documented_arrays_with_sampled_runs(tmp_path) -> None:
    result, arrays = certified_folder(tmp_path, "1/10")
    record = result.certificate.validation
    runs = record.runs + record.sampled.runs
    assert set(VALIDATION_ARRAYS) <= set(arrays)
    t, y, run = arrays["t"], arrays["y"], arrays["run"]
    assert t.ndim == 1 and y.shape == (len(t), 2) and run.shape == t.shape
    assert arrays["left"].shape == arrays["sampled"].shape == (runs,)
    assert arrays["sample_time"].shape == () and float(arrays["sample_time"]) == 0.1
    assert arrays["sampled"].tolist() == [False] * record.runs + [True] * record.sampled.runs
    assert np.all(np.diff(run) >= 0) and set(run.tolist()) == set(range(runs))
    for i in range(runs):
        ti = t[run == i]
        assert ti[0] == 0 and np.all(np.diff(ti) > 0) and len(ti) <= MAX_POINTS
    left, sampled = arrays["left"], arrays["sampled"]
    assert int(left[~sampled].sum()) == record.left_workspace
    assert int(left[sampled].sum()) == record.sampled.left_workspace
    assert str(arrays["problem_sha256"]) == result.certificate.problem_sha256
    inputs = load_inputs(tmp_path / "out")  # the report reads it
    assert inputs.validation_runs is not None and not inputs.warnings


def test_without_a_sample_time_the_runs_are_continuous_only(tmp_path) -> None:
    result, arrays = certified_folder(tmp_path, None)
    assert np.isnan(arrays["sample_time"]) and not arrays["sampled"].any()
    assert arrays["left"].shape == (result.certificate.validation.runs,)
    raw = json.loads((tmp_path / "out" / "certificate.json").read_text())
    assert "sampled" not in raw["validation"]  # the certificate does not grow
    assert "traces" not in raw["validation"] and "t" not in raw["validation"]


def test_trace_of_keeps_at_most_max_points_with_both_ends() -> None:
    t = np.linspace(0.0, 5.0, 2001)
    traj = SimpleNamespace(t=t, y=np.column_stack([t, -t]), left_workspace=True)
    trace = trace_of(traj, sampled=True)
    assert len(trace.t) <= MAX_POINTS and trace.t[0] == 0 and trace.t[-1] == 5.0
    assert trace.y.shape == (len(trace.t), 2) and trace.left and trace.sampled
    short = trace_of(SimpleNamespace(t=t[:3], y=np.zeros((3, 2)), left_workspace=False), False)
    assert len(short.t) == 3


def test_save_traces_layout(tmp_path) -> None:
    traces = (
        RunTrace(np.array([0.0, 1.0]), np.zeros((2, 3)), False, False),
        RunTrace(np.array([0.0, 0.5, 1.0]), np.ones((3, 3)), True, True),
    )
    path = save_traces(tmp_path / "data" / "validation.npz", traces, 0.01)
    with np.load(path) as data:
        assert data["run"].tolist() == [0, 0, 1, 1, 1] and data["y"].shape == (5, 3)
        assert data["left"].tolist() == [False, True] and data["sampled"].tolist() == [False, True]
        assert float(data["sample_time"]) == pytest.approx(0.01)
        assert "problem_sha256" not in data.files


def test_no_file_without_a_validation_or_its_runs(tmp_path) -> None:
    certificate = SimpleNamespace(validation=None, problem_sha256="0" * 64)
    assert write_validation(tmp_path, None, certificate) is None
    assert write_validation(tmp_path, SimpleNamespace(traces=()), certificate) is None
    assert not (tmp_path / "data").exists()

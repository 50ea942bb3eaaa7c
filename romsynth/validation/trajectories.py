"""Validation trajectories written beside a certificate for the review report.

``DIR/data/validation.npz`` (beside ``nominal.npz``) holds the ROM trajectory
y = pi(x(t)) of every validation run from the sampled starts in W (the falsifier's runs
are not kept), first the continuous-time runs, then, when the problem declares
``interface.sample_time``, the runs of the zero-order-hold loop from the same starts.
Each run is downsampled to at most :data:`MAX_POINTS` samples (its first and last kept).
The arrays:

``t`` : float, shape (N,)
    Times (s), run after run (each run's times increasing from 0).
``y`` : float, shape (N, n)
    pi(x(t)) at those times (n ROM states, in ``rom.states`` order).
``run`` : int, shape (N,)
    The index of the run each sample belongs to (0, 1, ..., runs - 1, non-decreasing).
``left`` : bool, shape (runs,)
    Whether the run left the workspace Y (it stops there: outside the guarantee's scope).
``sampled`` : bool, shape (runs,)
    True for the zero-order-hold runs, False for the continuous-time ones.
``sample_time`` : float, shape ()
    The declared sample time T (s), ``nan`` when the problem declares none.
``problem_sha256`` : str, shape ()
    The certificate's ``problem_sha256`` (the report uses the file only beside it).

The trajectories are not in ``certificate.json`` (it records the margins only): the
validation stage keeps them in :attr:`romsynth.validation.runs.Validation.traces`, and
the certify run carries that result to the writer (``run.context.validation``,
:func:`write_validation`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from romsynth.simulation.closed_loop import Trajectory
    from romsynth.validation.runs import Validation

__all__ = ["MAX_POINTS", "RunTrace", "save_traces", "trace_of", "write_validation"]

#: Samples kept per run.
MAX_POINTS = 400


@dataclass(frozen=True)
class RunTrace:
    """One validation run for the report: times, y = pi(x(t)), whether it left Y and
    whether it is a zero-order-hold run."""

    t: np.ndarray  # (k,)
    y: np.ndarray  # (k, n)
    left: bool
    sampled: bool


def trace_of(traj: Trajectory, sampled: bool, points: int = MAX_POINTS) -> RunTrace:
    """The run ``traj`` downsampled to at most ``points`` samples (first and last kept).

    Parameters
    ----------
    traj
        A simulated run with its ``y`` samples.
    sampled
        Whether it is a zero-order-hold run.
    points
        The most samples kept.

    Returns
    -------
    RunTrace
        Copies of the kept samples (the trajectory's arrays are not held).
    """
    count = len(traj.t)
    keep = np.unique(np.linspace(0, count - 1, min(points, count)).round().astype(int))
    return RunTrace(
        np.array(traj.t[keep], float),
        np.array(traj.y[keep], float),
        bool(traj.left_workspace),
        sampled,
    )


def save_traces(
    path: Path,
    traces: tuple[RunTrace, ...],
    sample_time: float | None,
    problem_sha256: str | None = None,
) -> Path:
    """Write ``traces`` to ``path`` in the module docstring's format.

    Parameters
    ----------
    path
        The ``.npz`` file written (its folder is created).
    traces
        The runs, in the order they get their indices.
    sample_time
        The declared sample time (s), or None (stored as ``nan``).
    problem_sha256
        The certificate's problem hash, stored when given (the report then refuses the
        file beside another certificate).

    Returns
    -------
    Path
        ``path``.
    """
    n = traces[0].y.shape[1] if traces else 0
    arrays = dict(
        t=np.concatenate([np.zeros(0)] + [tr.t for tr in traces]),
        y=np.concatenate([np.zeros((0, n))] + [tr.y for tr in traces]),
        run=np.concatenate(
            [np.zeros(0, dtype=int)]
            + [np.full(len(tr.t), i, dtype=int) for i, tr in enumerate(traces)]
        ),
        left=np.array([tr.left for tr in traces], dtype=bool),
        sampled=np.array([tr.sampled for tr in traces], dtype=bool),
        sample_time=np.float64(np.nan if sample_time is None else sample_time),
    )
    if problem_sha256 is not None:
        arrays["problem_sha256"] = np.array(problem_sha256)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)
    return path


def write_validation(folder: Path, validation: Validation | None, certificate: Any) -> Path | None:
    """Write ``folder/data/validation.npz`` for the certificate's validation.

    Parameters
    ----------
    folder
        The certificate folder (``data/`` is created in it).
    validation
        The validation stage's result (a certify run's ``run.context.validation``), None
        when certify ran without validation.
    certificate
        The certificate whose ``validation`` record the file is for (its
        ``problem_sha256`` is stored beside the arrays).

    Returns
    -------
    Path or None
        The file written, or None without a validation (or one that kept no runs).
    """
    if validation is None or not validation.traces:
        return None
    sample_time = None if validation.sampled is None else validation.sampled.sample_time
    path = Path(folder) / "data" / "validation.npz"
    return save_traces(path, validation.traces, sample_time, certificate.problem_sha256)

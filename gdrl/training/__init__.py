"""The parts of the training application that :func:`gdrl.train.train` is a table of contents of:
its state (:class:`TrainState`), phase timers, the metrics of a collected batch, and the
artefacts a run writes."""

from __future__ import annotations

from gdrl.training.artifacts import summary_table, trim_scalar_logs, write_artifacts
from gdrl.training.metrics import batch_metrics
from gdrl.training.state import LearningCurves, TrainState
from gdrl.training.timing import PhaseTimer, timed

__all__ = [
    "LearningCurves",
    "PhaseTimer",
    "TrainState",
    "batch_metrics",
    "summary_table",
    "timed",
    "trim_scalar_logs",
    "write_artifacts",
]

"""Greedy evaluation on a fixed set of episodes, and the metrics of each episode and of the set.

* :mod:`.episodes` -- :func:`run_episodes` and each episode's :class:`EpisodeResult`;
* :mod:`.summary` -- :func:`summarize` (rates and means), :func:`by_difficulty`, ``eval.json``
  (:func:`eval_payload`) and its pictures.
"""

from gdrl.evaluation.episodes import (
    PEDESTRIAN_METRICS,
    SUMMARY_METRICS,
    EpisodeResult,
    TimedPolicy,
    _pedestrian_metrics,
    episode_success,
    guide_dog_env,
    outcome,
    run_episodes,
)
from gdrl.evaluation.summary import (
    by_difficulty,
    eval_payload,
    plot_results,
    summarize,
    trajectory_records,
)

__all__ = [
    "PEDESTRIAN_METRICS",
    "SUMMARY_METRICS",
    "EpisodeResult",
    "TimedPolicy",
    "_pedestrian_metrics",
    "by_difficulty",
    "episode_success",
    "eval_payload",
    "guide_dog_env",
    "outcome",
    "plot_results",
    "run_episodes",
    "summarize",
    "trajectory_records",
]

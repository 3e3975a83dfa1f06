"""Model selection on validation episodes: keep the snapshot of the Q-network that scored best.

A DQN agent's greedy policy can move by tens of points between two evaluations of one run (a
corridor agent went from 95% to 47% safe success in 250k frames). With ``eval.select=best`` the
run scores its greedy policy every ``eval.select_every_frames`` on a validation set, maps of a
third seed (``eval.validation_seed``) that neither the training pools nor the held-out set use,
and ends with the snapshot that scored best there. The held-out evaluation then measures that
snapshot, so its numbers stay an unbiased estimate: the held-out maps took no part in choosing.
This is the "best model" of Stable-Baselines3's ``EvalCallback``, kept in memory and in the
checkpoint (so a resumed run keeps its best) rather than written as a second file.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Callable
from typing import Any

from gdrl.envs.factory import make_episode_set_env
from gdrl.evaluation import run_episodes, summarize
from gdrl.shield import shielded

__all__ = ["SELECTIONS", "BestSnapshot", "make_selection"]

log = logging.getLogger(__name__)

SELECTIONS = ("last", "best")


def make_selection(cfg, actor, device, *, shield=None) -> BestSnapshot | None:
    """The run's :class:`BestSnapshot` with ``eval.select=best``, else ``None``:
    ``eval.validation_episodes`` (default ``eval.episodes``) validation episodes of
    ``eval.validation_seed``, scored by ``optimized_metric``; under ``shield`` (a
    ``(policy, env) -> policy`` factory) if the run trains under one."""
    if cfg.eval.get("select", "last") != "best":
        return None
    env = make_episode_set_env(
        cfg,
        episodes=int(cfg.eval.get("validation_episodes") or cfg.eval.episodes),
        scenario_seed=int(cfg.eval.validation_seed),
        seed=int(cfg.seed) + 2,
        device=device,
    )
    metric, max_steps = str(cfg.get("optimized_metric", "success_rate")), int(cfg.eval.max_steps)
    policy = shielded(shield, actor, env)

    def score() -> float:
        return float(summarize(run_episodes(env, policy, max_steps=max_steps))[metric])

    return BestSnapshot(actor, score)


class BestSnapshot:
    """The best weights of ``actor`` so far by ``score()``, a callable that scores the actor's
    current weights (higher is better; :func:`make_selection` makes it the validation metric).

    :meth:`consider` scores the actor now and keeps a copy of its weights if they beat the best
    (ties keep the earlier); :meth:`restore` writes the best back into the actor, whose
    parameters are the ones the loss trains and the checkpoint saves, and keeps the weights it
    replaced: a run that stopped before ``algo.total_frames`` (``time_limit_min``) and is
    resumed trains on from them (:meth:`resume_last`), not from the snapshot.
    """

    def __init__(self, actor, score: Callable[[], float]) -> None:
        self.actor = actor
        self.score_fn = score
        self.score: float | None = None
        self.frames: int | None = None
        self.weights: dict[str, Any] | None = None
        self.last: dict[str, Any] | None = None  # the weights restore() replaced
        self.history: list[tuple[int, float]] = []  # (frames, score) of every validation

    def consider(self, frames: int) -> float:
        """Scores the actor at ``frames`` (once per ``frames``); returns the score."""
        if self.history and self.history[-1][0] == int(frames):
            return self.history[-1][1]
        score = float(self.score_fn())
        self.history.append((int(frames), score))
        if self.score is None or score > self.score:
            self.score, self.frames = score, int(frames)
            self.weights = copy.deepcopy(self.actor.state_dict())
            log.info("validation: %.3f at %d frames, the best so far", score, frames)
        return score

    def restore(self) -> None:
        """The best snapshot back into the actor (nothing if none was scored)."""
        if self.weights is not None:
            self.last = copy.deepcopy(self.actor.state_dict())
            self.actor.load_state_dict(self.weights)

    def resume_last(self) -> None:
        """The weights that :meth:`restore` replaced back into the actor, to train on."""
        if self.last is not None:
            self.actor.load_state_dict(self.last)
            self.last = None

    def facts(self) -> dict[str, Any]:
        """What the summary records of the selection."""
        return {
            "selected_frames": self.frames,
            "selected_validation_score": self.score,
            "validation_curve": [list(point) for point in self.history],
        }

    def state_dict(self) -> dict[str, Any]:
        return {
            "score": self.score,
            "frames": self.frames,
            "weights": self.weights,
            "history": self.history,
            "last": self.last,
        }

    def load_state_dict(self, state: dict[str, Any] | None) -> None:
        if not state:
            return
        self.score, self.frames = state["score"], state["frames"]
        self.weights = state["weights"]
        self.history = [tuple(point) for point in state.get("history", [])]
        self.last = state.get("last")

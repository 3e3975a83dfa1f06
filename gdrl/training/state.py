"""What a training run is at any moment: its agent, its counters and its learning curves; a
checkpoint is :meth:`TrainState.state_dict`, and resuming is :meth:`TrainState.load_state_dict`."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from gdrl.agent import Agent
from gdrl.training.selection import BestSnapshot

__all__ = ["LearningCurves", "TrainState"]


@dataclass
class LearningCurves:
    """Fig. 7 and 8 of a run: episode reward (and success) against frames, loss against updates."""

    frames: list[int] = field(default_factory=list)
    episode_reward: list[float] = field(default_factory=list)
    success: list[float] = field(default_factory=list)
    updates: list[int] = field(default_factory=list)
    loss: list[float] = field(default_factory=list)

    def add_episodes(self, frames: int, episode_reward: float, success: float | None) -> None:
        self.frames.append(frames)
        self.episode_reward.append(episode_reward)
        self.success.append(success)

    def add_loss(self, updates: int, loss: float) -> None:
        self.updates.append(updates)
        self.loss.append(loss)

    def as_dict(self) -> dict[str, list]:
        return asdict(self)


@dataclass
class TrainState:
    """The agent, frames collected, gradient updates made and the learning curves so far."""

    agent: Agent
    frames: int = 0
    updates: int = 0
    curves: LearningCurves = field(default_factory=LearningCurves)
    selection: BestSnapshot | None = None  # eval.select=best: the best validated snapshot

    def state_dict(self, *, buffer: bool = True) -> dict[str, Any]:
        """Everything a resumed run needs (with ``buffer``, the replay buffer too)."""
        counters = {"frames": self.frames, "updates": self.updates}
        return {
            **self.agent.state_dict(buffer=buffer),
            "state": {**counters, "history": self.curves.as_dict()},
            "selection": None if self.selection is None else self.selection.state_dict(),
        }

    def load_state_dict(self, payload: dict[str, Any], *, what: str) -> None:
        """Restores a :meth:`state_dict`; ``what`` names a network that does not fit."""
        self.agent.load_state_dict(payload, what=what)
        counters = payload["state"]
        self.frames, self.updates = int(counters["frames"]), int(counters["updates"])
        self.curves = LearningCurves(**counters["history"])
        if self.selection is not None:
            self.selection.load_state_dict(payload.get("selection"))
            self.selection.resume_last()  # a run that ended on its snapshot trains on from its end

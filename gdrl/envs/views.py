"""What several stages of a step read of the worlds' state, computed once per state."""

from __future__ import annotations

from torch import Tensor

from gdrl.sim import kinematics

__all__ = ["StateViews"]


class StateViews:
    """Mixin for :class:`~gdrl.envs.guide_dog.GuideDogEnv`: the maps, the follower's pose, the
    hitch angle and the current target of its worlds, each computed once per value of what it
    depends on. The contacts, the rewards and the observation of a step all read them: at
    B = 1024 each is a few tensor ops of tens of microseconds.

    The pair state, the episodes and the target indices are replaced, never edited, when they
    change, so their identities key the values. The values are handed out in the env's output
    as they are: an edit of one in place is seen only by readers of the same state, and the
    env reads none after its step's output is made."""

    _memo = None  # {name: (the tensors it depends on, its value)}

    def _of_state(self, name: str, inputs: tuple, compute):
        """``compute()``, or its value for these ``inputs`` if it ran on them already."""
        if self._memo is None:
            self._memo = {}
        kept = self._memo.get(name)
        if kept is None or any(a is not b for a, b in zip(kept[0], inputs, strict=True)):
            kept = self._memo[name] = (inputs, compute())
        return kept[1]

    def _map_index(self) -> Tensor:
        episode = self._episode
        return self._of_state("map_index", (episode,), lambda: self.pool.map_index[episode])

    def _follower_pose(self) -> Tensor:
        """The person's pose: where the cane puts them, or their follower model
        (``env.follower``) says they are."""
        state, model = self._state, self.follower
        if model.rigid:
            return self._of_state("follower_pose", (state,), lambda: self.pair.follower_pose(state))
        inputs = (state, *model.token())
        return self._of_state("follower_pose", inputs, lambda: model.pose(state))

    def _hitch_angle(self) -> Tensor:
        """The angle between the robot's heading and the cane to the person."""
        state = self._state
        if self.follower.rigid:
            return self._of_state("hitch_angle", (state,), lambda: kinematics.hitch_angle(state))
        pose = self._follower_pose()
        inputs = (state, pose)
        return self._of_state(
            "hitch_angle", inputs, lambda: kinematics.wrap_angle(state[:, 2] - pose[:, 2])
        )

    def _current_target(self) -> Tensor:
        episode, index = self._episode, self._target_index
        return self._of_state("target", (episode, index), lambda: self.pool.targets[episode, index])

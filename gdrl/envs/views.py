"""What several stages of a step read of the worlds' state, computed once per state."""

from __future__ import annotations

from torch import Tensor

from gdrl.sim import kinematics

__all__ = ["StateViews"]


class StateViews:
    """Mixin for :class:`~gdrl.envs.guide_dog.GuideDogEnv`: the maps, the follower's pose, the
    hitch angle and the current target of its worlds, each computed once per state. The contacts,
    the rewards and the observation of a step all read them: at B = 1024 each is a few tensor
    ops of tens of microseconds. The pair state, the episodes and the target indices are
    replaced, never edited, when they change, so their identities key the values."""

    _memo = None  # (the key, {name: value})

    def _of_state(self, name: str, compute):
        """``compute()``, or its value for this state if it ran already."""
        key = (self._state, self._episode, self._target_index)
        if self._memo is None or any(a is not b for a, b in zip(self._memo[0], key, strict=True)):
            self._memo = (key, {})
        values = self._memo[1]
        if name not in values:
            values[name] = compute()
        return values[name]

    def _map_index(self) -> Tensor:
        return self._of_state("map_index", lambda: self.pool.map_index[self._episode])

    def _follower_pose(self) -> Tensor:
        return self._of_state("follower_pose", lambda: self.pair.follower_pose(self._state))

    def _hitch_angle(self) -> Tensor:
        return self._of_state("hitch_angle", lambda: kinematics.hitch_angle(self._state))

    def _current_target(self):
        return self._of_state(
            "target", lambda: self.pool.targets[self._episode, self._target_index]
        )

"""``gdrl/GuideDog-v0``: one world as a gymnasium env, for libraries that want one (SB3 and the like).

It drives a ``GuideDogEnv`` of batch 1 and converts to numpy; observations are the ``vector``
observation (``Box``, float32) or a single ``frames`` image (``Box``, uint8, ``(1, S, S)``; stack
with gymnasium's ``FrameStackObservation``). ``info`` carries the ground truth of each step.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch

from gdrl.envs.guide_dog import GuideDogEnv

__all__ = ["GuideDogGymEnv"]

_INFO_KEYS = ("robot_pose", "follower_pose", "hitch_angle", "success", "local_target")


class GuideDogGymEnv(gym.Env):
    """A single guide-dog world; keyword arguments are ``GuideDogEnv``'s (``batch_size`` excluded)."""

    metadata: ClassVar[dict] = {"render_modes": []}

    def __init__(self, **kwargs: Any) -> None:
        if "batch_size" in kwargs:
            raise ValueError("gdrl/GuideDog-v0 is one world; use gdrl.GuideDogEnv for batches")
        kwargs.setdefault("pool_size", 16)
        kwargs.setdefault("device", "cpu")
        self.env = GuideDogEnv(batch_size=[1], **kwargs)
        self._key = "observation" if self.env.observation_kind == "vector" else "pixels"
        spec = self.env.observation_spec[self._key]
        if self._key == "observation":
            self.observation_space = gym.spaces.Box(-1.0, 1.0, spec.shape[1:], np.float32)
        else:
            self.observation_space = gym.spaces.Box(0, 255, spec.shape[1:], np.uint8)
        self.action_space = gym.spaces.Discrete(self.env.n_actions)
        self._td = None

    def _obs(self, td) -> np.ndarray:
        return td.get(self._key)[0].cpu().numpy()

    def _info(self, td) -> dict[str, Any]:
        info = {k: td.get(k)[0].cpu().numpy() for k in _INFO_KEYS}
        info["robot_collision"] = bool(td.get(("collision", "robot"))[0])
        info["follower_collision"] = bool(td.get(("collision", "follower"))[0])
        info["jackknife"] = bool(td.get(("collision", "jackknife"))[0])
        info["reward_terms"] = {k: float(v[0]) for k, v in td.get("reward_terms").items()}
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.env.set_seed(seed)
        self._td = self.env.reset()
        return self._obs(self._td), self._info(self._td)

    def step(self, action):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        self._td.set("action", torch.as_tensor([int(action)], device=self.env.device))
        out = self.env.step(self._td).get("next")
        self._td = out
        reward = float(out.get("reward")[0, 0])
        terminated = bool(out.get("terminated")[0, 0])
        truncated = bool(out.get("truncated")[0, 0])
        return self._obs(out), reward, terminated, truncated, self._info(out)

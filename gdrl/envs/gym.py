"""``gdrl/GuideDog-v0``: one world as a gymnasium env, for libraries that want one (SB3 and the like).

It drives a ``GuideDogEnv`` of batch 1 and converts to numpy; observations are the ``vector``
observation (``Box``, float32) or a single ``frames`` image (``Box``, uint8, ``(1, S, S)``; stack
with gymnasium's ``FrameStackObservation``). ``info`` carries the ground truth of each step: the
poses, each contact flag of :data:`gdrl.safety.CONTACT_FLAGS` (the cane's measured whatever
``collide_cane``), the reward terms; and, on an episode's last step, ``safe_success``, scored by
:func:`gdrl.safety.is_safe_success` over the contacts of the whole episode.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch

from gdrl.envs.guide_dog import GuideDogEnv
from gdrl.safety import CONTACT_FLAGS, cane_contacts, is_safe_success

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
        if kwargs.get("observation_history", 1) != 1:  # the base env's vectors, one at a time
            raise ValueError(
                "gdrl/GuideDog-v0 gives one observation a step; stack them with gymnasium's "
                "FrameStackObservation instead of observation_history"
            )
        if kwargs.get("frame_pair_state"):  # a Box space holds the image alone
            raise ValueError("gdrl/GuideDog-v0 gives the frame alone; no frame_pair_state")
        self.env = GuideDogEnv(batch_size=[1], **kwargs)
        self._key = "pixels" if self.env.observation_kind == "frames" else "observation"
        spec = self.env.observation_spec[self._key]
        if self._key == "observation":
            self.observation_space = gym.spaces.Box(-1.0, 1.0, spec.shape[1:], np.float32)
        else:
            self.observation_space = gym.spaces.Box(0, 255, spec.shape[1:], np.uint8)
        self.action_space = gym.spaces.Discrete(self.env.n_actions)
        self._td = None
        self._touched = dict.fromkeys(CONTACT_FLAGS, False)  # over the episode so far

    def _obs(self, td) -> np.ndarray:
        return td.get(self._key)[0].cpu().numpy()

    def _contacts(self, td) -> dict[str, bool]:
        """This step's contact flags, :data:`~gdrl.safety.CONTACT_FLAGS`."""
        collision = td.get("collision")
        flags = {
            "robot_collision": bool(collision["robot"][0]),
            "follower_collision": bool(collision["follower"][0]),
            "jackknife": bool(collision["jackknife"][0]),
            "pedestrian_collision": "pedestrian" in collision.keys()
            and bool(collision["pedestrian"][0]),
        }
        env = self.env
        people = None if env.crowd is None else (env.crowd.position, env.crowd.radius)
        state = torch.cat((td.get("robot_pose"), td.get("follower_pose")[:, 2:]), dim=-1)
        map_index = td.get("map_index").reshape(-1)
        person = None if env.follower.rigid else td.get("follower_pose")[:, :2]
        cane = cane_contacts(env.pair, env.pool.grids, map_index, state, people, person)
        flags["cane_collision"] = bool(cane["obstacle"][0] | cane["person"][0])
        return flags

    def _info(self, td, *, done: bool = False) -> dict[str, Any]:
        info = {k: td.get(k)[0].cpu().numpy() for k in _INFO_KEYS}
        contacts = self._contacts(td)
        info.update(contacts)
        self._touched = {k: self._touched[k] or contacts[k] for k in CONTACT_FLAGS}
        info["reward_terms"] = {k: float(v[0]) for k, v in td.get("reward_terms").items()}
        if done:
            info["safe_success"] = is_safe_success({**self._touched, "success": info["success"]})
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.env.set_seed(seed)
        self._td = self.env.reset()
        info = self._info(self._td)
        self._touched = dict.fromkeys(CONTACT_FLAGS, False)  # an episode's contacts come from steps
        return self._obs(self._td), info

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
        info = self._info(out, done=terminated or truncated)
        return self._obs(out), reward, terminated, truncated, info

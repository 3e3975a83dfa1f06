"""The shield: a Q-value policy whose actions the exact model must be able to keep safe."""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torch import Tensor
from torchrl.modules import QValueModule

from gdrl.baselines.model import model_move, model_state, unsafe
from gdrl.safety.people import nearest_gaps, visible_people
from gdrl.sim import kinematics

__all__ = ["SHIELD_FALLBACKS", "SHIELD_KNOWLEDGE", "Shield"]

SHIELD_KNOWLEDGE = ("pair", "map", "crowd")  # what a shield knows (the package docstring)
SHIELD_FALLBACKS = ("policy", "longest")  # what it does where no action is safe and no plan left


class Shield:
    """``policy`` with the actions masked from which the model cannot keep the pair safe.

    Each step, for every world at once, it rolls the env's own dynamics
    (:mod:`gdrl.baselines.model`) ``horizon`` steps ahead under each first action followed by
    ``primitives`` actions, each held for an equal share of the rest (``n ** (1 + primitives)``
    sequences, rolled out as a tree: sequences that share a start share its steps). A first
    action is safe if one of its continuations never breaks the rule ``knows`` guards
    (:data:`SHIELD_KNOWLEDGE`). TorchRL's ``QValueModule`` then takes the policy's best safe
    action. Where none is safe, it follows the continuation that made its last action safe,
    while that lasts and the pair is where the plan put it; with no plan either, ``fallback``
    decides. It writes ``action_mask`` and ``shielded`` (``(B, 1)``: the action was replaced)
    beside the policy's keys, and ``shield_proposal`` (the policy's own action) with
    ``shield_unsafe_proposal`` (``(B, 1)``: the search ruled it out and found another safe),
    what :func:`gdrl.shield.punishments` learns from.

    ``crowd`` adds the people the robot sees (:func:`gdrl.safety.people.visible_people`), each
    walking on at their velocity, to ``map``'s rule over the first ``people_horizon`` steps: a
    continuation breaks it where a body of the pair comes within ``margin`` of a predicted
    person *and* closer than the pair standing where it is would be (the reciprocity of
    :class:`~gdrl.baselines.VelocityObstaclePolicy`: the people avoid the pair, which answers
    for its own motion; a person walking up to a standing pair is theirs to avoid). Its plan
    was found safe against the people as they were predicted then, and is followed without
    asking whether they walked as predicted.

    What it rules out reaches as far as the horizon: a pair that every continuation of
    ``horizon`` steps leaves unsafe is past saving by the time the shield sees it. The model is
    the rigid cane without faults; other envs are refused.

    Args:
        policy: a module writing ``action_value`` and ``action`` (a ``QValueActor``).
        env: the :class:`~gdrl.envs.guide_dog.GuideDogEnv` it acts in (its pair, actions, maps).
        knows: ``pair`` (no jackknife, from the pair's state), ``map`` (no contact either) or
            ``crowd`` (nor coming too near a person who walks on).
        horizon: [steps] of each rollout, the first action's step included.
        primitives: held actions after the first one.
        margin: [m] (``crowd``) the clearance from every body to a predicted person.
        people_horizon: [steps] (``crowd``) of the rollout the people are predicted over; null:
            the whole horizon.
        fallback: where no action is safe and no plan is left, ``policy`` (its own action) or
            ``longest`` (its best among the first actions a continuation keeps safe longest).
    """

    def __init__(
        self, policy, env, *, knows: str = "pair", horizon: int = 6, primitives: int = 1,
        margin: float = 0.3, people_horizon: int | None = None, fallback: str = "policy",
    ) -> None:  # fmt: skip
        if knows not in SHIELD_KNOWLEDGE:
            raise ValueError(f"shield.knows must be one of {SHIELD_KNOWLEDGE}, got {knows!r}")
        if int(primitives) < 1:
            raise ValueError(f"shield.primitives must be >= 1, got {primitives}")
        if int(horizon) < 1 + int(primitives):
            raise ValueError(
                f"shield.horizon must be >= 1 + primitives = {1 + int(primitives)} steps, got "
                f"{horizon}"
            )
        if not env.follower.rigid or env.perturb is not None:
            raise ValueError(
                "a shield's model is the rigid cane without faults: env.follower.model=rigid and "
                "no env.perturbations"
            )
        self._check_people(env, knows, margin, people_horizon, horizon)
        if fallback not in SHIELD_FALLBACKS:
            raise ValueError(f"shield.fallback must be one of {SHIELD_FALLBACKS}, got {fallback!r}")
        if getattr(policy, "spec", None) is None:
            raise TypeError(
                f"a shield filters a Q-value policy (action_value, a spec); got {type(policy)}"
            )
        self.policy, self.env, self.knows = policy, env, knows
        self.horizon, self.primitives = int(horizon), int(primitives)
        self.margin, self.fallback = float(margin), fallback
        self.people_horizon = self.horizon if people_horizon is None else int(people_horizon)
        rest = self.horizon - 1  # split as evenly as it goes, the later segments the longer
        self.segments = [1] + [
            rest // self.primitives + (i >= self.primitives - rest % self.primitives)
            for i in range(self.primitives)
        ]
        self.select = QValueModule(spec=policy.spec, action_mask_key="action_mask")
        n, device = env.action_set.n, env.device
        held = torch.cartesian_prod(*[torch.arange(n, device=device)] * self.primitives)
        lengths = torch.tensor(self.segments[1:], device=device)
        # (n ** primitives, horizon - 1): the actions of each continuation, in the tree's order
        self.continuations = held.reshape(-1, self.primitives).repeat_interleave(lengths, dim=1)
        self._plan = None  # the backup: the continuation of the last action a search found safe

    @staticmethod
    def _check_people(env, knows, margin, people_horizon, horizon) -> None:
        if knows != "crowd":
            return
        if getattr(env, "crowd", None) is None:
            raise ValueError("shield.knows=crowd needs people: env.pedestrians.count > 0")
        if not margin >= 0:
            raise ValueError(f"shield.margin must be >= 0 [m], got {margin}")
        if people_horizon is not None and not 1 <= int(people_horizon) <= int(horizon):
            raise ValueError(
                f"shield.people_horizon must be in [1, horizon = {horizon}] steps, got "
                f"{people_horizon}"
            )

    @classmethod
    def for_policy(cls, policy, env, **kwargs) -> Shield:
        """What ``conf/shield/*.yaml`` builds (``_partial_``), called with the policy and env."""
        return cls(policy, env, **kwargs)

    def safe_actions(self, td: TensorDictBase) -> Tensor:
        """``(B, n)`` bool: the first actions from which some continuation stays safe over the
        horizon, for the worlds of an env output ``td``."""
        now = model_state(td, self.env)
        return self._search(now, td["episode_index"][:, 0], self._people(td, now))[0]

    def _people(self, td: TensorDictBase, now: TensorDictBase) -> TensorDict | None:
        """(``crowd``) the people seen in each world of ``td`` and the pair's state ``now``,
        to roll out beside the pair; None for the other shields."""
        if self.knows != "crowd":
            return None
        return self.crowd(*visible_people(self.env, td), now["state"])

    def crowd(self, centres: Tensor, velocity: Tensor, radii: Tensor, start: Tensor) -> TensorDict:
        """``(B,)``: people ``(B, N, 2)`` positions and velocities, ``(B, N)`` radii, with the
        gaps ``standing`` ``(B, people_horizon, N)`` from the pair at rest in ``start``
        ``(B, 4)`` to each of them as they walk on, once per world rather than per rollout."""
        steps = torch.arange(1, self.people_horizon + 1, device=start.device) * self.env.dt
        ahead = centres[:, None] + velocity[:, None] * steps[None, :, None, None]  # (B, H, N, 2)
        b, h, n = ahead.shape[:3]
        standing = nearest_gaps(
            self.env.pair,
            start.repeat_interleave(h, dim=0),
            ahead.reshape(b * h, n, 2),
            radii.repeat_interleave(h, dim=0),
        ).reshape(b, h, n)
        fields = {"centres": centres, "velocity": velocity, "radii": radii, "standing": standing}
        return TensorDict(fields, batch_size=[b], device=start.device)

    def _search(self, current, episode: Tensor, people=None) -> tuple[Tensor, Tensor, Tensor]:
        """:meth:`safe_actions` from the model state ``current`` ``(B,)`` (and, for ``crowd``,
        the ``people`` of :meth:`_people`); per world and first action, its first safe
        continuation in :attr:`continuations`' order (``(B, n)``; 0 where none is safe); and
        the most steps one of its continuations keeps the rule (``(B, n)``; ``horizon``: safe)."""
        env, n, b = self.env, self.env.action_set.n, current.batch_size[0]
        broken = torch.zeros(b, dtype=torch.bool, device=env.device)
        lasted = torch.zeros(b, dtype=torch.long, device=env.device)
        step = 0
        for length in self.segments:  # each rollout branches into every action, held
            current = current.repeat_interleave(n, dim=0)
            episode, broken = episode.repeat_interleave(n), broken.repeat_interleave(n)
            lasted = lasted.repeat_interleave(n)
            people = None if people is None else people.repeat_interleave(n, dim=0)
            action = torch.arange(n, device=env.device).repeat(broken.shape[0] // n)
            for _ in range(length):
                step += 1
                current, unsafe_now = self._step(current, action, episode)
                if people is not None and step <= self.people_horizon:
                    unsafe_now = unsafe_now | self._intrudes(current["state"], people, step)
                broken = broken | unsafe_now
                lasted = lasted + (~broken).long()
        ok = (~broken).reshape(b, n, -1)
        return ok.any(-1), ok.int().argmax(-1), lasted.reshape(b, n, -1).amax(-1)

    def _step(self, current, action, episode) -> tuple[TensorDictBase, Tensor]:
        """One model step of the rollouts and whether each broke the rule guarded."""
        env = self.env
        level, speed, turn_rate, state = model_move(env, current, action)
        nxt = current.clone(False).update(
            {"level": level, "speed": speed, "turn_rate": turn_rate, "state": state}
        )
        if self.knows == "pair":  # the pair's motion alone: no map lookups
            return nxt, kinematics.hitch_angle(state).abs() > env.robot.max_hitch_angle
        contact = env.contacts(state, env.pool.map_index[episode], margins=False, cane=True)
        return nxt, unsafe(contact)

    def _intrudes(self, state: Tensor, people: TensorDict, step: int) -> Tensor:
        """``(R,)``: whether the pair in ``state`` ``(R, 4)``, ``step`` steps on, is within the
        margin of a person walking on and closer than standing at its start would be."""
        ahead = people["centres"] + people["velocity"] * (self.env.dt * step)
        moving = nearest_gaps(self.env.pair, state, ahead, people["radii"])
        standing = people["standing"][:, step - 1]
        return (moving < standing.clamp(max=self.margin)).any(-1)

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        """The policy's best safe action for each world of ``td`` (TorchRL's rollouts and
        collectors call a policy with the tensordict alone)."""
        return self.act(td)

    def act(self, td: TensorDictBase, explore=None) -> TensorDictBase:
        """:meth:`__call__`, after which ``explore`` (a module such as TorchRL's
        ``EGreedyModule`` reading ``action_mask``) may swap the action for another allowed one;
        the plan the shield keeps is the one of the action taken."""
        td = self.policy(td)
        proposed, values = td["action"].clone(), td["action_value"].clone()
        n, rows = self.env.action_set.n, torch.arange(td.batch_size[0], device=self.env.device)
        now = model_state(td, self.env)
        episode = td["episode_index"][:, 0]
        safe, continuation, lasting = self._search(now, episode, self._people(td, now))
        found = safe.any(-1)
        backup = self._backup(now)  # a plan found safe earlier, where the world kept to it
        follow = ~found & (backup >= 0)
        if self.fallback == "longest":  # no action safe, no plan: those that keep it longest
            last_resort = lasting == lasting.amax(-1, keepdim=True)
        else:  # the policy's own argmax stands
            last_resort = torch.ones_like(safe)
        mask = torch.where(
            follow[:, None],
            torch.nn.functional.one_hot(backup.clamp(min=0), n).bool(),
            torch.where(found[:, None], safe, last_resort),
        )
        td.set("action_mask", mask)
        self.select(td)  # writes the masked values into action_value: the policy's go back
        td.set("action_value", values)
        replaced = (td["action"] != proposed).reshape(rows.shape[0], -1).any(-1, keepdim=True)
        td.set("shielded", replaced)  # the shield's own replacements, not exploration's
        own = _indices(proposed, values)
        # the policy's own action ruled out where another was safe: a punishment's transition
        td.set("shield_proposal", proposed)
        td.set("shield_unsafe_proposal", (found & ~safe[rows, own])[:, None])
        if explore is not None:
            td = explore(td)
        action = td["action"]
        chosen = _indices(action, values)
        self._remember(now, chosen, found, follow, self.continuations[continuation[rows, chosen]])
        return td

    def forget(self) -> None:
        """Drops the plans kept so far (the next step of every world searches afresh)."""
        self._plan = None

    def _backup(self, now: TensorDictBase) -> Tensor:
        """``(B,)``: the next action of each world's plan, or -1 where there is none: the plan
        has run out, or the world (model state ``now``) is not where the plan put it (a new
        episode, a disturbance)."""
        plan, b = self._plan, now.batch_size[0]
        if plan is None or plan["actions"].shape[0] != b:
            return torch.full((b,), -1, dtype=torch.long, device=self.env.device)
        gap = now["state"] - plan["state"]
        gap[:, 2:] = kinematics.wrap_angle(gap[:, 2:])  # headings: across +-pi too
        there = (gap.abs() <= 1e-4).all(-1)
        there &= (now["speed"] - plan["speed"]).abs() <= 1e-4
        there &= (now["turn_rate"] - plan["turn_rate"]).abs() <= 1e-4
        left = plan["step"] < plan["actions"].shape[1]
        step = plan["step"].clamp(max=plan["actions"].shape[1] - 1)
        action = plan["actions"].gather(1, step[:, None])[:, 0]
        return torch.where(there & left, action, -1)

    def _remember(self, now, chosen: Tensor, found: Tensor, follow: Tensor, actions: Tensor):
        """Keeps each world's plan: the safe continuation of ``chosen`` where a search found one,
        the old plan a step on where the world followed it, none otherwise; and where the model
        puts the world next (from its state ``now``), to tell next step whether it kept to it."""
        b, h = chosen.shape[0], self.horizon - 1
        old = self._plan
        step = torch.zeros(b, dtype=torch.long, device=chosen.device)
        if old is not None and old["actions"].shape[0] == b:
            actions = torch.where(follow[:, None], old["actions"], actions)
            step = torch.where(follow, old["step"] + 1, step)
        step = torch.where(found | follow, step, h)  # h: no plan
        _, speed, turn_rate, state = model_move(self.env, now, chosen)
        self._plan = {
            "actions": actions,
            "step": step,
            "state": state,
            "speed": speed,
            "turn_rate": turn_rate,
        }

    def stats(self) -> dict:
        """What an evaluation's summary records of the shield."""
        stats = {
            "shield": self.knows,
            "shield_horizon_steps": self.horizon,
            "shield_primitives": self.primitives,
            "shield_fallback": self.fallback,
        }
        if self.knows == "crowd":
            stats.update(shield_margin=self.margin, shield_people_horizon_steps=self.people_horizon)
        return stats


def _indices(action: Tensor, values: Tensor) -> Tensor:
    """``(B,)``: the index of each world's ``action``, one-hot (shaped as the ``values``) or not."""
    return action.argmax(-1) if action.shape == values.shape else action.reshape(-1)

"""Training under a shield: the collection policy that explores among the shield's actions."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.modules import EGreedyModule

from gdrl.envs.factory import guide_dog_env

__all__ = [
    "ShieldedExploration",
    "punishments",
    "shield_label",
    "shield_punish",
    "shielded",
    "trained_shield",
]


class ShieldedExploration(torch.nn.Module):
    """The collection policy of a run that trains under a shield.

    ``shield`` (a :class:`~gdrl.shield.Shield` over the Q-value actor) takes the best action it
    finds safe and writes ``action_mask``; ``egreedy`` (TorchRL's ``EGreedyModule``, built with
    ``action_mask_key="action_mask"``) then swaps it, with probability epsilon, for a random
    action among the safe ones, before the shield keeps its plan for the action taken. The agent
    thus only ever tries actions the shield allows, as it will act when deployed under the same
    shield (Alshiekh et al. 2018's preemptive shield). TorchRL's ``Collector`` calls it as any
    ``td -> td`` policy.

    ``random_frames``: the first frames act uniformly at random among the safe actions, as the
    collector's own ``init_random_frames`` would among all of them (give the collector 0 then).
    A module holding the shield's policy, so that the collector finds its weights and device.
    TorchRL's ``Collector`` calls its policy once when it is built, to find its output keys:
    :meth:`restart` after building one forgets that call.
    """

    def __init__(self, shield, egreedy: EGreedyModule, *, random_frames: int = 0) -> None:
        if getattr(egreedy, "action_mask_key", None) is None:
            raise ValueError(
                "a shielded exploration's epsilon-greedy module draws among the shield's "
                "action_mask: build it with action_mask_key='action_mask'"
            )
        super().__init__()
        self.shield, self.egreedy = shield, egreedy
        self.policy = shield.policy  # the Q-value actor: a submodule, its weights the agent's
        self.random_frames = int(random_frames)  # host-side count of the frames still random
        self.random = EGreedyModule(  # epsilon 1: every action drawn among the mask's
            egreedy.spec,
            eps_init=1.0,
            eps_end=1.0,
            action_key=egreedy.action_key,
            action_mask_key=egreedy.action_mask_key,
            device=egreedy.eps_init.device,
        )

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        explore = self.random if self.random_frames > 0 else self.egreedy
        self.random_frames -= td.numel() if self.random_frames > 0 else 0
        return self.shield.act(td, explore=explore)

    def restart(self, random_frames: int) -> None:
        """``random_frames`` random frames ahead and no plan in the shield, as if never called."""
        self.random_frames = int(random_frames)
        self.shield.forget()


def punishments(data: TensorDictBase, reward: float) -> TensorDictBase:
    """The transitions a run under a shield learns from beside those it took (``shield.punish``):
    for each step of the collector batch ``data`` where the shield ruled out the policy's own
    action while another was safe (``shield_unsafe_proposal``, :meth:`Shield.act`), that action
    (``shield_proposal``) from the same observation, earning ``reward`` and ending there, as
    the contact or jackknife the model foresaw would. Alshiekh et al. (2018) punish the unsafe
    action (with the state that follows): without it the agent never learns the value of the
    actions it is kept from. ``(K,)``, one per marked step; the next observation is the step's
    own, whose value a terminal target multiplies by 0."""
    flat = data.reshape(-1)
    # boolean indexing waits for the mask: once per collector batch, in the training loop
    out = flat[flat["shield_unsafe_proposal"].reshape(-1)].clone()
    out.set("action", out["shield_proposal"])
    out.set(("next", "reward"), torch.full_like(out["next", "reward"], float(reward)))
    for key in ("done", "terminated"):
        out.set(("next", key), torch.ones_like(out["next", key]))
    if ("next", "truncated") in out.keys(include_nested=True):
        out.set(("next", "truncated"), torch.zeros_like(out["next", "truncated"]))
    return out


def shielded(build, policy, env):
    """``policy`` under the shield that ``build`` (``(policy, env) -> policy``, e.g.
    :meth:`~gdrl.shield.Shield.for_policy`) makes for the guide-dog env inside ``env``;
    ``policy`` itself when ``build`` is ``None``."""
    if build is None:
        return policy
    base = guide_dog_env(env)
    if base is None:
        raise ValueError("a shield needs gdrl's guide-dog env (its model and maps)")
    return build(policy, base)


def shield_suffix(worn: str | None, trained: str | None) -> str:
    """What an agent's name gains for the shield it runs under (``worn``) beside the one it
    trained under (``trained``), so that a report never pools the two: `` + map shield`` for
    one it did not train under, `` + no shield`` where it trained under one and runs without."""
    if worn is None:
        return " + no shield" if trained else ""
    return f" + {worn} shield" if worn != trained else ""


def trained_shield(config) -> str | None:
    """The name of the shield a run config trained under (``shield=pair|map|crowd``), or ``None``."""
    shield = config.get("shield") or {}
    return str(shield.get("name")) if shield.get("build") else None


def shield_punish(config) -> float | None:
    """A run config's ``shield.punish`` (:func:`punishments`' reward), or ``None``: off."""
    punish = (config.get("shield") or {}).get("punish")
    return None if punish is None else float(punish)


def shield_label(config) -> str | None:
    """How a run's name shows the shield it trained under (``crowd shield``; ``crowd shield,
    punish -1`` where ``shield.punish`` also stored the agent's ruled-out actions), or ``None``:
    so that a report never pools runs with and without the punishment."""
    shield = trained_shield(config)
    if shield is None:
        return None
    punish = shield_punish(config)
    return f"{shield} shield" + (f", punish {punish:g}" if punish is not None else "")

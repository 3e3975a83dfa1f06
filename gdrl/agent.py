"""The D3QN agent from TorchRL parts: Q-value actor, exploration, loss, target updater, optimiser
and replay buffer.

:func:`build_agent` assembles all of them from a run config (``model``, ``algo``, ``compile``)
and an env's specs, for training, evaluation and benchmarks alike; :meth:`Agent.update` is one
gradient step. The ``make_*`` factories it uses take plain arguments, for code of your own.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import torch
from tensordict.nn import TensorDictSequential
from tensordict.utils import NestedKey
from torchrl.data import (
    LazyTensorStorage,
    PrioritizedSampler,
    RandomSampler,
    ReplayBuffer,
    TensorDictReplayBuffer,
)
from torchrl.envs import CatFrames, Compose, EnvBase
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate

from gdrl.compiling import compile_or_eager
from gdrl.envs.factory import STACKED_OBSERVATION, STACKED_PIXELS
from gdrl.objectives import large_margin_loss

__all__ = [
    "Agent",
    "build_agent",
    "loss_keys",
    "make_exploration",
    "make_loss",
    "make_qvalue_actor",
    "make_replay_buffer",
    "make_target_updater",
    "observation_key",
    "observation_keys",
]


# what a checkpoint keeps of the buffer; its transform (the frame stacker) holds no data
_BUFFER_PARTS = ("storage", "sampler", "writer")


@dataclass
class Agent:
    """The D3QN agent of a run: what acts, what learns, and what it learns from."""

    actor: QValueActor  # greedy Q-value actor (evaluation)
    # actor + epsilon-greedy exploration (collection); under a training shield (cfg.shield)
    # the epsilon-greedy draws among the shield's action_mask (gdrl.shield.ShieldedExploration)
    policy: TensorDictSequential
    egreedy: EGreedyModule
    loss: DQNLoss  # holds the Q-network and its target network
    target_updater: SoftUpdate | HardUpdate
    optimizer: torch.optim.Optimizer
    buffer: ReplayBuffer
    to_store: Callable  # a collector batch -> what the buffer keeps (see make_replay_buffer)
    loss_fn: Callable  # the loss module, compiled or eager
    max_grad_norm: float
    device: torch.device
    prioritized: bool = False
    scheduler: torch.optim.lr_scheduler.LRScheduler | None = None  # algo.lr_schedule
    demos: ReplayBuffer | None = None  # expert transitions, kept for the whole run (DQfD)
    demo_margin: float = 0.8
    demo_weight: float = 1.0

    def update(self, batch, demo=None) -> torch.Tensor:
        """One gradient step on a sampled ``batch``: loss, backward, clip, Adam, target network,
        priorities. Returns the (detached) loss.

        ``demo``: expert transitions (from :attr:`demos`) learnt from as DQfD does: the TD loss
        on ``batch`` and ``demo`` together, plus ``demo_weight`` times the large-margin loss
        that puts the expert's action ``demo_margin`` above the others. ``batch`` may then be
        ``None`` (pre-training on demonstrations alone).
        """
        if demo is None:
            loss_td = self.loss_fn(batch)
            loss = loss_td["loss"]
        else:
            loss_td = self.loss_fn(demo if batch is None else torch.cat([batch, demo]))
            q = self.loss.value_network(demo.select(*self.actor.in_keys).clone())
            supervised = large_margin_loss(q["action_value"], demo["action"], self.demo_margin)
            loss = loss_td["loss"] + self.demo_weight * supervised
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.loss.parameters(), self.max_grad_norm)
        self.optimizer.step()
        if self.scheduler is not None:
            self.scheduler.step()
        self.target_updater.step()
        if self.prioritized:
            self.buffer.update_tensordict_priority(batch)
        return loss.detach()

    def state_dict(self, *, buffer: bool = True) -> dict[str, Any]:
        """Networks, optimiser, exploration and (with ``buffer``) the replay buffer's contents."""
        return {
            "loss": self.loss.state_dict(),  # the Q-network and its target
            "optimizer": self.optimizer.state_dict(),
            "egreedy": self.egreedy.state_dict(),
            "scheduler": None if self.scheduler is None else self.scheduler.state_dict(),
            "buffer": self._buffer_state() if buffer else None,
        }

    def load_state_dict(self, payload: Mapping[str, Any], *, what: str) -> None:
        """The inverse of :meth:`state_dict`; ``what`` names a network that does not fit."""
        from gdrl.checkpoint import CheckpointError, load_loss_state

        load_loss_state(self.loss, payload, what=what)
        self.optimizer.load_state_dict(payload["optimizer"])
        self.egreedy.load_state_dict(payload["egreedy"])
        if self.scheduler is not None and payload.get("scheduler") is not None:
            self.scheduler.load_state_dict(payload["scheduler"])
        for part, part_state in (payload.get("buffer") or {}).items():
            if part not in ("filled", *_BUFFER_PARTS):  # a file names no other attribute
                raise CheckpointError(f"{what}: its buffer has an unknown part {part!r}")
            if part == "filled":  # the storage's filled part, written back in place
                self.buffer.storage.set(torch.arange(len(part_state)), part_state)
            else:
                getattr(self.buffer, part).load_state_dict(part_state)

    def _buffer_state(self) -> dict[str, Any]:
        """The replay buffer's sampler, writer and storage. A storage not yet full is saved as
        its filled part alone (TorchRL's ``state_dict`` holds the whole preallocated capacity:
        124 MB for the default run), which loading writes back at the same indices."""
        storage = self.buffer.storage
        state = {part: getattr(self.buffer, part).state_dict() for part in _BUFFER_PARTS}
        filled = len(storage)
        if 0 < filled < storage.max_size:
            del state["storage"]
            state["filled"] = storage[:filled].clone()
        return state


def build_agent(cfg, env: EnvBase, device, *, fused: bool | None = None) -> Agent:
    """The agent of run config ``cfg`` for ``env``: ``cfg.model.network`` (instantiated with the
    env's action count), ``cfg.algo`` and ``cfg.compile`` (the loss under ``torch.compile``, with
    an eager fallback). ``fused``: Adam's fused kernel; default on for cpu and cuda. A run that
    trains under a shield (``cfg.shield.build``) explores among the actions it leaves."""
    from hydra.utils import instantiate

    algo, device = cfg.algo, torch.device(device)
    network = instantiate(cfg.model.network, num_actions=env.action_spec.space.n)
    actor = make_qvalue_actor(network, env, observation_keys(env), device)
    shield = cfg.get("shield") or {}
    mask = "action_mask" if shield.get("build") else None
    policy, egreedy = make_exploration(actor, env, algo.exploration, device, action_mask_key=mask)
    loss = make_loss(
        actor, gamma=algo.gamma, loss_function=algo.loss_function, double_dqn=algo.double_dqn
    )
    target_updater = make_target_updater(loss, algo.target_update)
    if fused is None:
        fused = device.type in ("cpu", "cuda")
    optimizer = torch.optim.Adam(loss.parameters(), lr=algo.lr, fused=fused or None)
    scheduler = make_lr_scheduler(optimizer, algo)
    buffer, to_store = make_replay_buffer(
        env,
        size=int(algo.buffer_size),
        batch_size=int(algo.batch_size),
        prioritized=bool(algo.prioritized),
        alpha=algo.priority_alpha,
        beta=algo.priority_beta,
        keys=loss_keys(loss),  # only what the loss reads: the env's ground truth stays out
        n_steps=int(algo.n_steps),
    )
    return Agent(
        actor=actor,
        policy=policy,
        egreedy=egreedy,
        loss=loss,
        target_updater=target_updater,
        optimizer=optimizer,
        scheduler=scheduler,
        buffer=buffer,
        to_store=to_store,
        loss_fn=compile_or_eager(loss, what="compile=true") if cfg.get("compile") else loss,
        max_grad_norm=float(algo.max_grad_norm),
        device=device,
        prioritized=bool(algo.prioritized),
    )


def total_updates(algo) -> int:
    """The gradient steps of a run: ``num_updates`` for each batch ``k`` (of ``ceil(total_frames
    / frames_per_batch)``) that ends with ``k * frames_per_batch >= init_random_frames``."""
    per_batch = int(algo.frames_per_batch)
    batches = -(-int(algo.total_frames) // per_batch)
    first = max(-(-int(algo.init_random_frames) // per_batch), 1)
    return max(batches - first + 1, 0) * int(algo.num_updates)


def make_lr_scheduler(optimizer, algo) -> torch.optim.lr_scheduler.LRScheduler | None:
    """``algo.lr_schedule``: ``constant`` (none) or ``cosine``, torch's cosine annealing from
    ``lr`` to ``lr_final * lr`` over the run's :func:`total_updates`."""
    kind = algo.get("lr_schedule", "constant")
    if kind == "constant":
        return None
    return torch.optim.lr_scheduler.CosineAnnealingLR(
        optimizer, T_max=max(total_updates(algo), 1), eta_min=float(algo.lr_final) * algo.lr
    )


def observation_keys(env: EnvBase) -> list[str]:
    """The keys the network reads: :func:`observation_key`, then ``"pair_state"`` beside frames
    (``env.frame_pair_state``)."""
    key = observation_key(env)
    extra = ["pair_state"] if "pair_state" in env.observation_spec.keys() else []
    return [key, *extra]


def observation_key(env: EnvBase) -> str:
    """The key the network reads: stacked frames or vectors if the env has them, else
    ``"observation"``."""
    keys = env.observation_spec.keys()
    for stacked in (STACKED_PIXELS, STACKED_OBSERVATION):
        if stacked in keys:
            return stacked
    if "observation" in keys:
        return "observation"
    if "pixels" in keys:
        return "pixels"
    raise ValueError(f"no observation the agent can read among {sorted(map(str, keys))}")


def make_qvalue_actor(
    network: torch.nn.Module, env: EnvBase, in_key: str | Sequence[str], device
) -> QValueActor:
    """TorchRL's ``QValueActor`` over ``network``, which reads ``in_key`` (one key or several,
    in the order of its arguments); lazy layers are initialised on a fake batch."""
    in_keys = [in_key] if isinstance(in_key, str) else list(in_key)
    actor = QValueActor(network, in_keys=in_keys, spec=env.action_spec_unbatched).to(device)
    with torch.no_grad():
        actor(env.fake_tensordict().to(device))
    return actor


def make_exploration(
    actor: QValueActor, env: EnvBase, cfg: Mapping[str, Any], device, *, action_mask_key=None
):
    """``actor`` followed by TorchRL's ``EGreedyModule``; returns ``(policy, egreedy)``.

    ``eps_init == eps_end`` gives the paper's constant epsilon; otherwise it anneals linearly over
    ``annealing_frames``. ``action_mask_key``: random actions only among the ones it allows.
    """
    egreedy = EGreedyModule(
        env.action_spec_unbatched,
        eps_init=cfg["eps_init"],
        eps_end=cfg["eps_end"],
        annealing_num_steps=max(int(cfg["annealing_frames"]), 1),
        action_mask_key=action_mask_key,
        device=device,
    )
    return TensorDictSequential(actor, egreedy), egreedy


def make_loss(actor: QValueActor, *, gamma: float, loss_function: str, double_dqn: bool) -> DQNLoss:
    """TorchRL's ``DQNLoss`` with a delayed target network (eq. 6 when ``double_dqn``)."""
    loss = DQNLoss(
        actor,
        loss_function=loss_function,
        delay_value=True,
        double_dqn=double_dqn,
        action_space=actor.spec,
    )
    loss.make_value_estimator(gamma=gamma)
    return loss


def make_target_updater(loss: DQNLoss, cfg: Mapping[str, Any]):
    """``SoftUpdate`` (Polyak, ``tau``) or ``HardUpdate`` (copy every ``interval`` updates)."""
    kind = cfg["kind"]
    if kind == "soft":
        return SoftUpdate(loss, tau=float(cfg["tau"]))
    if kind == "hard":
        return HardUpdate(loss, value_network_update_interval=int(cfg["interval"]))
    raise ValueError(f"algo.target_update.kind must be soft or hard, got {kind!r}")


def make_replay_buffer(
    env: EnvBase,
    *,
    size: int,
    batch_size: int,
    prioritized: bool = False,
    alpha: float = 0.6,
    beta: float = 0.4,
    device="cpu",
    keys: Sequence[NestedKey] | None = None,
    n_steps: int = 1,
):
    """A replay buffer on TorchRL's ``LazyTensorStorage``; returns ``(buffer, to_store)``.

    ``to_store(batch)`` turns a collector batch ``(B, T)`` into what the buffer keeps:

    * vector observations (their ``env.observation_history`` stacks too, as the env built them,
      so n-step targets read the right next stack), or frames an env stacks itself:
      transitions, flattened, in a ``TensorDictReplayBuffer`` (optionally prioritized);
    * gdrl frames: single uint8 frames only, in a storage that keeps each world's time axis, stacked
      back at sampling by the env's own ``CatFrames`` (``make_rb_transform_and_sampler``), so the
      buffer holds each frame once instead of ``frame_stack`` times. With ``n_steps > 1``
      (TorchRL's ``MultiStep`` rewrote each next state to the one up to ``n_steps`` on) the next
      stack is kept as the env built it: it cannot be rebuilt from the current stack's frames.

    ``keys``: what the buffer keeps of each transition, e.g. :func:`loss_keys`; ``None`` keeps
    everything the env emits (its ground truth included, which only costs copies).
    """
    storage_device = device
    transforms = getattr(env, "transform", None)
    transforms = list(transforms) if isinstance(transforms, Compose) else [transforms]
    catframes = next((t for t in transforms if isinstance(t, CatFrames)), None)
    if catframes is not None and catframes.out_keys[0] == STACKED_OBSERVATION:
        catframes = None  # a vector history: the stacks are small, stored as the env gave them
    if catframes is None:  # vectors, or frames stacked by the env itself (highway)
        sampler = (
            PrioritizedSampler(size, alpha=alpha, beta=beta) if prioritized else RandomSampler()
        )
        buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(size, device=storage_device),
            sampler=sampler,
            batch_size=batch_size,
            priority_key="td_error",
        )
        if keys is None:
            return buffer, lambda batch: batch.reshape(-1)
        return buffer, lambda batch: batch.select(*keys, strict=False).reshape(-1)
    if prioritized:
        raise ValueError("algo.prioritized is supported for vector observations only")
    return _frame_slice_buffer(env, catframes, size, batch_size, storage_device, keys, n_steps)


def _frame_slice_buffer(env, catframes, size, batch_size, storage_device, keys, n_steps):
    """:func:`make_replay_buffer` for gdrl frames: single frames on each world's time axis,
    restacked at sampling from slices of one episode (and the next stacks under n-step targets)."""
    # strict_length: the transform reshapes the sample to (batch, N); one shorter slice (at an
    # episode start) would shift every later stack. The price: an episode's first N - 1 steps
    # are never the sampled transition (they still fill the stacks of later ones).
    _, sampler = catframes.make_rb_transform_and_sampler(
        batch_size=batch_size, traj_key=("collector", "traj_ids"), strict_length=True
    )
    # TorchRL's sampler, our stacking: the offline CatFrames that comes with the sampler builds
    # frame-sized masks (cumsum, flips) to pad windows that cross an episode start, about 1 s per
    # 256 samples of 4 x 64 x 64 here; with strict_length no window crosses one, so stacking is a cat.
    transform = partial(
        _stack_slices,
        n=catframes.N,
        key=catframes.in_keys[0],
        out_key=catframes.out_keys[0],
        dim=catframes.dim,
        stored_next=n_steps > 1,
    )
    worlds = env.batch_size[0]
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(max(size // worlds, 1) * worlds, ndim=2, device=storage_device),
        sampler=sampler,
        transform=transform,
        batch_size=batch_size,
    )
    stacked = catframes.out_keys[0]
    rebuilt = [stacked] if n_steps > 1 else [stacked, ("next", stacked)]
    if keys is None:
        return buffer, lambda batch: batch.exclude(*rebuilt)
    # the single frames stand in for their stack; the slice sampler needs the trajectory ids
    single = {stacked: catframes.in_keys[0]}
    if n_steps == 1:
        single["next", stacked] = ("next", catframes.in_keys[0])
    kept = [single.get(k, k) for k in keys] + [("collector", "traj_ids")]
    return buffer, lambda batch: batch.select(*kept, strict=False)


def _stack_slices(td, *, n: int, key, out_key, dim: int, stored_next: bool = False):
    """Slices of ``n`` consecutive steps of one episode, flat ``(S * n,)``, to their last
    transition with the stacks the env's ``CatFrames`` built online: ``out_key`` is the slice's
    ``n`` frames, ``("next", out_key)`` the last ``n - 1`` and the next frame, unless
    ``stored_next``: the buffer stored the next stack itself (n-step targets)."""
    td = td.reshape(-1, n)
    frames = td.get(key).unbind(1)
    last = td[:, -1]
    last.set(out_key, torch.cat(frames, dim))
    if not stored_next:
        last.set(("next", out_key), torch.cat((*frames[1:], last.get(("next", key))), dim))
    return last


def loss_keys(loss: DQNLoss) -> list[NestedKey]:
    """The keys ``loss`` reads: its ``in_keys`` and the n-step discount exponent (``MultiStep``)."""
    return [*loss.in_keys, loss.value_estimator.tensor_keys.steps_to_next_obs]

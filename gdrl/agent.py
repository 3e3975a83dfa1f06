"""Factories of the D3QN agent from TorchRL parts: Q-value actor, exploration, loss, target
updater and replay buffer. Each takes plain arguments (or a config node) and an env's specs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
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

from gdrl.envs.factory import STACKED_PIXELS

__all__ = [
    "loss_keys",
    "make_exploration",
    "make_loss",
    "make_qvalue_actor",
    "make_replay_buffer",
    "make_target_updater",
    "observation_key",
]


def observation_key(env: EnvBase) -> str:
    """The key the network reads: stacked frames if the env has them, else ``"observation"``."""
    keys = env.observation_spec.keys()
    if STACKED_PIXELS in keys:
        return STACKED_PIXELS
    if "observation" in keys:
        return "observation"
    if "pixels" in keys:
        return "pixels"
    raise ValueError(f"no observation the agent can read among {sorted(map(str, keys))}")


def make_qvalue_actor(network: torch.nn.Module, env: EnvBase, in_key: str, device) -> QValueActor:
    """TorchRL's ``QValueActor`` over ``network``; lazy layers are initialised on a fake batch."""
    actor = QValueActor(network, in_keys=[in_key], spec=env.action_spec_unbatched).to(device)
    with torch.no_grad():
        actor(env.fake_tensordict().to(device))
    return actor


def make_exploration(actor: QValueActor, env: EnvBase, cfg: Mapping[str, Any], device):
    """``actor`` followed by TorchRL's ``EGreedyModule``; returns ``(policy, egreedy)``.

    ``eps_init == eps_end`` gives the paper's constant epsilon; otherwise it anneals linearly over
    ``annealing_frames``.
    """
    egreedy = EGreedyModule(
        env.action_spec_unbatched,
        eps_init=cfg["eps_init"],
        eps_end=cfg["eps_end"],
        annealing_num_steps=max(int(cfg["annealing_frames"]), 1),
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
):
    """A replay buffer on TorchRL's ``LazyTensorStorage``; returns ``(buffer, to_store)``.

    ``to_store(batch)`` turns a collector batch ``(B, T)`` into what the buffer keeps:

    * vector observations (or frames an env stacks itself): transitions, flattened, in a
      ``TensorDictReplayBuffer`` (optionally prioritized);
    * gdrl frames: single uint8 frames only, in a storage that keeps each world's time axis, stacked
      back at sampling by the env's own ``CatFrames`` (``make_rb_transform_and_sampler``), so the
      buffer holds each frame once instead of ``frame_stack`` times.

    ``keys``: what the buffer keeps of each transition, e.g. :func:`loss_keys`; ``None`` keeps
    everything the env emits (its ground truth included, which only costs copies).
    """
    storage_device = device
    transforms = getattr(env, "transform", None)
    transforms = list(transforms) if isinstance(transforms, Compose) else [transforms]
    catframes = next((t for t in transforms if isinstance(t, CatFrames)), None)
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
    )
    worlds = env.batch_size[0]
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(max(size // worlds, 1) * worlds, ndim=2, device=storage_device),
        sampler=sampler,
        transform=transform,
        batch_size=batch_size,
    )
    if keys is None:
        return buffer, lambda batch: batch.exclude(STACKED_PIXELS, ("next", STACKED_PIXELS))
    # the single frames stand in for their stack; the slice sampler needs the trajectory ids
    single = {
        STACKED_PIXELS: catframes.in_keys[0],
        ("next", STACKED_PIXELS): ("next", catframes.in_keys[0]),
    }
    kept = [single.get(k, k) for k in keys] + [("collector", "traj_ids")]
    return buffer, lambda batch: batch.select(*kept, strict=False)


def _stack_slices(td, *, n: int, key, out_key, dim: int):
    """Slices of ``n`` consecutive steps of one episode, flat ``(S * n,)``, to their last
    transition with the stacks the env's ``CatFrames`` built online: ``out_key`` is the slice's
    ``n`` frames, ``("next", out_key)`` the last ``n - 1`` and the next frame."""
    td = td.reshape(-1, n)
    frames = td.get(key).unbind(1)
    last = td[:, -1]
    last.set(out_key, torch.cat(frames, dim))
    last.set(("next", out_key), torch.cat((*frames[1:], last.get(("next", key))), dim))
    return last


def loss_keys(loss: DQNLoss) -> list[NestedKey]:
    """The keys ``loss`` reads: its ``in_keys`` and the n-step discount exponent (``MultiStep``)."""
    return [*loss.in_keys, loss.value_estimator.tensor_keys.steps_to_next_obs]

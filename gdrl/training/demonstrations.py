"""Learning from an expert's demonstrations (DQfD, Hester et al. 2018) in a training run.

``algo.demonstrations`` names the expert (a ``conf/policy`` config: the lattice planner by
default) and how much of it to keep. :func:`add_demonstrations` drives the training env's own
scenario pool with it and stores the transitions in a replay buffer of their own that lasts
the whole run (:attr:`gdrl.agent.Agent.demos`); :func:`pretrain` learns from them alone before
the first collection. Every update then samples both buffers (:meth:`gdrl.agent.Agent.update`).
"""

from __future__ import annotations

import logging
import time

from hydra.utils import instantiate
from omegaconf import DictConfig
from torchrl.data.postprocs import MultiStep

from gdrl.agent import Agent, loss_keys, make_replay_buffer
from gdrl.baselines.demonstrations import collect_demonstrations
from gdrl.envs.factory import guide_dog_env, make_env

__all__ = ["add_demonstrations", "pretrain"]

log = logging.getLogger(__name__)


def add_demonstrations(cfg: DictConfig, agent: Agent, device) -> int:
    """Fills ``agent.demos`` with ``algo.demonstrations.frames`` expert transitions; returns how
    many were kept (those the expert drove from a plan)."""
    algo, demos = cfg.algo, cfg.algo.demonstrations
    began = time.perf_counter()
    env = make_env(cfg, batch_size=[int(demos.worlds)], device=device)
    expert = instantiate(demos.expert.build)(guide_dog_env(env))
    postproc = MultiStep(gamma=algo.gamma, n_steps=int(algo.n_steps)) if algo.n_steps > 1 else None
    data = collect_demonstrations(env, expert, int(demos.frames), postproc=postproc)
    buffer, to_store = make_replay_buffer(
        env,
        size=data.numel(),
        batch_size=int(demos.batch_size),
        keys=loss_keys(agent.loss),
        n_steps=int(algo.n_steps),
    )
    buffer.extend(to_store(data))
    agent.demos = buffer
    agent.demo_margin, agent.demo_weight = float(demos.margin), float(demos.weight)
    log.info(
        "demonstrations: %d transitions of %s in %.1f s",
        data.numel(),
        demos.expert.name,
        time.perf_counter() - began,
    )
    return data.numel()


def pretrain(agent: Agent, updates: int) -> int:
    """``updates`` gradient steps on demonstrations alone; returns how many were made."""
    for _ in range(updates):
        agent.update(None, agent.demos.sample().to(agent.device))
    return updates

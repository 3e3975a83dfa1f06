"""How far imitation alone gets: the default network trained on an expert's demonstrations only.

    python examples/imitation_probe.py --updates 8000 --every 1000

The lattice planner drives ``--frames`` transitions of the training pool
(:func:`gdrl.baselines.demonstrations.collect_demonstrations`); the agent of ``make train``
then learns from them alone (the TD and large-margin losses of
:meth:`gdrl.agent.Agent.update`), and every ``--every`` updates prints how often its greedy
action is the planner's on the demonstrations and how it does on the 64 held-out episodes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from torchrl.data.postprocs import MultiStep

from gdrl.agent import build_agent, loss_keys, make_replay_buffer
from gdrl.baselines import LatticePolicy
from gdrl.baselines.demonstrations import collect_demonstrations
from gdrl.envs.factory import guide_dog_env, make_env
from gdrl.evaluation import run_episodes, summarize

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=19200)
    parser.add_argument("--updates", type=int, default=8000)
    parser.add_argument("--every", type=int, default=1000)
    parser.add_argument("--batch", type=int, default=256)
    args = parser.parse_args(argv)
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose(config_name="train", overrides=["compile=false"])
    torch.manual_seed(0)
    env = make_env(cfg)
    expert = LatticePolicy(guide_dog_env(env))
    data = collect_demonstrations(env, expert, args.frames, postproc=MultiStep(0.99, 3))
    held_out = make_env(cfg, batch_size=[64], pool_size=64, scenario_seed=100000, seed=1)
    agent = build_agent(cfg, env, "cpu")
    agent.demos, to_store = make_replay_buffer(
        env, size=data.numel(), batch_size=args.batch, keys=loss_keys(agent.loss)
    )
    agent.demos.extend(to_store(data))
    for done in range(args.every, args.updates + 1, args.every):
        for _ in range(args.every):
            agent.update(None, agent.demos.sample())
        with torch.no_grad():
            chosen = agent.actor(data.select("observation").clone())["action"]
        agreement = (chosen == data["action"]).float().mean()
        s = summarize(run_episodes(held_out, agent.actor, max_steps=300))
        print(
            f"{done:>6} updates: agreement {agreement:.3f}, success {s['success_rate']:.3f}, "
            f"robot {s['robot_collision_rate']:.3f}, follower {s['follower_collision_rate']:.3f}, "
            f"jackknife {s['jackknife_rate']:.3f}",
            flush=True,
        )


if __name__ == "__main__":
    main()

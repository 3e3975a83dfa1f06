"""How people get through a passage's doors and crossings: the share of people who reach the far
end of their walkway (``env.pedestrians.layout=walkway``) within a time, the pair standing
where it starts (``env/actions=stop``, SLOWER to a standstill), per door width.

    python benchmarks/passages.py --json outputs/bench/passages.json

A measurement of the people model, not of speed: it is why the ``doorway`` suite's doors are
1.4-1.8 m wide (:mod:`gdrl.world.passages.doorway`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script
from hydra import compose, initialize_config_dir
from tensordict import TensorDict

from gdrl.envs.factory import make_episode_set_env

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def reached(suite: str, overrides: list[str], worlds: int, seconds: float) -> float:
    """The share of people who reached their walkway's first end within ``seconds``."""
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("evaluate", overrides=[f"env/crowd={suite}", "env/actions=stop", *overrides])
    env = make_episode_set_env(cfg, episodes=worlds, scenario_seed=100000, seed=0, device="cpu")
    td = env.reset(TensorDict({"start_episode": torch.arange(worlds).view(-1, 1)}, [worlds]))
    crowd, slower = env.crowd, env.action_set.names.index("SLOWER")
    first_goal = crowd.goal.clone()
    turned = torch.zeros(crowd.goal.shape[:2], dtype=torch.bool)
    for _ in range(round(seconds / env.dt)):  # one env step for all worlds at a time
        td["action"] = torch.full((worlds,), slower)
        td = env.step_mdp(env.step(td))
        turned |= (crowd.goal - first_goal).norm(dim=-1) > 0.1  # walking back: it got there
    return float(turned.float().mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=64)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    rows = []
    for low, high in ((0.85, 1.2), (1.2, 1.4), (1.4, 1.6), (1.6, 1.8)):
        width = f"env.doorway.door_width=[{low},{high}]"
        share = reached("doorway", [width], args.worlds, args.seconds)
        rows.append({"suite": "doorway", "door_width_m": [low, high], "reached": share})
    rows.append(
        {"suite": "junction", "reached": reached("junction", [], args.worlds, args.seconds)}
    )
    for row in rows:
        print(
            f"{row['suite']:9s} doors {row.get('door_width_m', '-')!s:12s} reached {row['reached']:.3f}"
        )
    if args.json:
        write_records(Path(args.json), rows)


if __name__ == "__main__":
    main()

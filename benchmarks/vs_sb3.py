"""gdrl's training loop against Stable-Baselines3's DQN at equal settings, in the same run.

    python benchmarks/vs_sb3.py --json outputs/bench/vs_sb3.json     # needs `pip install -e .[bench]`

Both train on the guide-dog world for ``--frames`` frames from scratch, and the rate is frames over
the seconds of the training loop itself (construction and the final evaluation excluded):

* **gdrl**: ``gdrl.train.train`` on ``conf/train.yaml`` (``algo=d3qn_fast``), 64 batched worlds;
* **SB3**: ``stable_baselines3.DQN`` on ``gdrl/GuideDog-v0`` in a ``DummyVecEnv`` of the same 64
  worlds, with the same batch size, buffer size, learning starts, n-step returns, soft target
  (tau), learning rate and replay ratio: ``train_freq`` 16 steps of the 64 copies (1024 frames)
  with ``num_updates`` gradient steps each, as gdrl's collector batch and updates.

Networks have the same layers: for vectors gdrl's dueling MLP (256, 256, 256 trunk, 256-unit value
and advantage streams) and SB3's MLP ``net_arch=[256, 256, 256, 256]`` (SB3's DQN has no dueling
head); for frames both use the paper's conv trunk (``gdrl.models.paper_conv_trunk``, SB3 through a
features extractor) with a 256-unit head, on 4 stacked 64 x 64 frames (``VecFrameStack`` for SB3).
Without stable-baselines3 installed the SB3 rows are reported as skipped. Hydra overrides after
``--`` apply to gdrl's config; with the default ``compile=true`` the loss's compilation (~10 s)
falls inside the timed loop, which weighs on short runs.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from _records import write_records  # benchmarks/ is on sys.path when run as a script
from _train import run_gdrl, train_config


def run_sb3(cfg) -> dict:
    try:
        import gymnasium as gym
        from stable_baselines3 import DQN
        from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
        from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack
    except ImportError:
        return {
            "trainer": "stable-baselines3 DQN",
            "skipped": "not installed (pip install -e .[bench])",
        }
    import gdrl  # noqa: F401  (registers gdrl/GuideDog-v0)
    from gdrl.models import paper_conv_trunk

    algo, env_cfg = cfg.algo, cfg.env
    worlds = int(env_cfg.batch_size[0])
    observation = str(env_cfg.observation)
    steps_per_batch = int(algo.frames_per_batch) // worlds
    venv = DummyVecEnv(
        [
            lambda i=i: gym.make("gdrl/GuideDog-v0", observation=observation, seed=i)
            for i in range(worlds)
        ]
    )
    if observation == "frames":
        venv = VecFrameStack(venv, int(env_cfg.frame_stack), channels_order="first")

        class PaperTrunk(BaseFeaturesExtractor):
            """gdrl's Table 2 conv trunk as an SB3 features extractor."""

            def __init__(self, space):
                trunk = paper_conv_trunk(space.shape[0])
                with torch.no_grad():
                    size = trunk(torch.zeros(1, *space.shape)).shape[-1]
                super().__init__(space, features_dim=size)
                self.trunk = trunk

            def forward(self, x):
                return self.trunk(x)

        policy, policy_kwargs = (
            "CnnPolicy",
            {
                "features_extractor_class": PaperTrunk,
                "net_arch": [256],
            },
        )
    else:
        policy, policy_kwargs = "MlpPolicy", {"net_arch": [256, 256, 256, 256]}
    total = int(algo.total_frames)
    model = DQN(
        policy,
        venv,
        learning_rate=float(algo.lr),
        buffer_size=int(algo.buffer_size),
        learning_starts=int(algo.init_random_frames),
        batch_size=int(algo.batch_size),
        tau=float(algo.target_update.tau),
        gamma=float(algo.gamma),
        train_freq=(steps_per_batch, "step"),
        gradient_steps=int(algo.num_updates),
        n_steps=int(algo.n_steps),
        target_update_interval=1,
        exploration_fraction=min(1.0, int(algo.exploration.annealing_frames) / total),
        exploration_initial_eps=float(algo.exploration.eps_init),
        exploration_final_eps=float(algo.exploration.eps_end),
        max_grad_norm=float(algo.max_grad_norm),
        policy_kwargs=policy_kwargs,
        device="cpu",
        seed=int(cfg.seed),
    )
    start = time.perf_counter()
    model.learn(total_timesteps=total)
    seconds = time.perf_counter() - start
    venv.close()
    return {
        "trainer": "stable-baselines3 DQN",
        "frames": int(model.num_timesteps),
        "seconds": seconds,
        "frames_per_s": model.num_timesteps / seconds,
    }


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--observation", choices=["vector", "frames", "both"], default="vector")
    parser.add_argument("--frames", type=int, default=20480, help="frames each trainer collects")
    parser.add_argument(
        "--updates", type=int, help="gradient steps per 1024 frames (default: d3qn_fast's 32)"
    )
    parser.add_argument("--buffer", type=int, default=200_000, help="replay buffer transitions")
    parser.add_argument(
        "overrides",
        nargs="*",
        help="Hydra overrides of conf/train.yaml for gdrl (e.g. compile=false)",
    )
    args = parser.parse_args(argv)
    if args.frames < 4096:
        parser.error(f"--frames must be >= 4096 (past the 2048 random frames), got {args.frames}")
    if args.updates is not None and args.updates < 1:
        parser.error(f"--updates must be >= 1, got {args.updates}")
    if args.buffer < 256:
        parser.error(f"--buffer must hold at least one batch (256), got {args.buffer}")
    kinds = ["vector", "frames"] if args.observation == "both" else [args.observation]
    records = []
    print(f"{'trainer':<24} {'obs':>7} {'frames':>7} {'seconds':>8} {'frames/s':>9} {'ratio':>6}")
    for kind in kinds:
        cfg = train_config(
            kind, args.frames, updates=args.updates, buffer=args.buffer, overrides=args.overrides
        )
        rows = [run_gdrl(cfg), run_sb3(cfg)]
        for row in rows:
            row.update(
                gdrl_overrides=args.overrides,
                observation=kind,
                replay_ratio=cfg.algo.num_updates * cfg.algo.batch_size / cfg.algo.frames_per_batch,
            )
        ours = rows[0]["frames_per_s"]
        for row in rows:
            if "skipped" in row:
                print(f"{row['trainer']:<24} {kind:>7}   skipped: {row['skipped']}")
                continue
            row["gdrl_speedup"] = ours / row["frames_per_s"]
            print(
                f"{row['trainer']:<24} {kind:>7} {row['frames']:>7} {row['seconds']:>8.1f} "
                f"{row['frames_per_s']:>9,.0f} {row['gdrl_speedup']:>6.1f}",
                flush=True,
            )
        records += rows
    if args.json:
        write_records(args.json, records)
    return records


if __name__ == "__main__":
    main()

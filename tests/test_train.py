"""The Hydra training app: configs compose, a tiny run writes its artefacts, resume, bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from hydra.utils import instantiate

from gdrl.checkpoint import CheckpointError, load_checkpoint
from gdrl.config import ConfigError
from gdrl.train import train
from gdrl.training import summary_table
from tests.conftest import TINY, composed

# summary rates and the per-episode flag each is the share of
RATES = (
    ("success_rate", "success"),
    ("robot_collision_rate", "robot_collision"),
    ("follower_collision_rate", "follower_collision"),
    ("cane_collision_rate", "cane_collision"),
    ("jackknife_rate", "jackknife"),
    ("timeout_rate", "timeout"),
)


@pytest.mark.parametrize("model", ["dueling_mlp", "d3qn"])
def test_model_group_instantiates(model):
    cfg = composed(f"model={model}")
    net = instantiate(cfg.model.network, num_actions=5)
    x = torch.zeros(2, 4, 64, 64) if model == "d3qn" else torch.zeros(2, 70)
    assert net(x).shape == (2, 5)


@pytest.mark.parametrize("algo", ["d3qn_paper", "d3qn_fast"])
def test_algo_group(algo):
    cfg = composed(f"algo={algo}")
    assert cfg.algo.double_dqn and cfg.algo.loss_function == "smooth_l1"
    if algo == "d3qn_paper":  # Table 3, exactly
        assert (cfg.algo.batch_size, cfg.algo.buffer_size, cfg.algo.gamma, cfg.algo.lr) == (
            64,
            10000,
            0.99,
            1e-4,
        )
        assert cfg.algo.exploration.eps_init == cfg.algo.exploration.eps_end == 0.2


@pytest.mark.parametrize("logger", ["csv", "none"])
def test_logger_group(logger, tmp_path):
    cfg = composed(f"logger={logger}")
    if logger == "csv":
        instantiate(cfg.logger, log_dir=str(tmp_path)).log_scalar("train/x", 1.0, step=0)
        assert list(tmp_path.rglob("x.csv"))
    else:
        assert "_target_" not in cfg.logger


def test_tiny_run_writes_checkpoint_eval_and_plots(tmp_path):
    summary = train(composed(*TINY), tmp_path)
    for name in (
        "checkpoint.pt",
        "eval.json",
        "episode_reward.png",
        "loss.png",
        "trajectories.png",
    ):
        assert (tmp_path / name).is_file(), name
    written = json.loads((tmp_path / "eval.json").read_text())
    assert written["summary"]["episodes"] == 4 == len(written["episodes"])
    rows = written["episodes"]
    for key, flag in RATES:  # each rate is its episodes' share
        assert summary[key] == np.mean([bool(r[flag]) for r in rows]), key
    assert summary["mean_return"] == pytest.approx(np.mean([r["episode_return"] for r in rows]))
    assert summary["mean_steps"] == np.mean([r["steps"] for r in rows])
    assert list((tmp_path / "train").rglob("loss.csv"))
    # the Fig. 6 paths of the first eval.plot_episodes episodes, start to end
    paths = written["trajectories"]
    assert len(paths) == 4 and paths[0]["episode"] == 0
    assert len(paths[0]["robot_xy"]) == written["episodes"][0]["steps"] + 1
    # where the time went: the five parts; the simulator's seconds (TorchRL's Timer) are moved
    # out of the collector's, which leaves the policy's, so neither may be negative
    seconds = summary["time_s"]
    assert (
        set(seconds)
        == set(summary["time_share"])
        == {"env", "policy", "replay", "learner", "other"}
    )
    assert all(v >= 0 for v in seconds.values()) and seconds["env"] > 0
    ckpt = load_checkpoint(tmp_path / "checkpoint.pt")
    assert ckpt["state"]["frames"] == 1024 and ckpt["state"]["updates"] > 0


def test_tiny_run_at_seed_0_gives_its_pinned_summary(tmp_path):
    """``debug=tiny`` at seed 0 on the pinned torch, with the fixed-radius arcs: the held-out
    summary is a pure function of the config, and these are the numbers gdrl gave before it
    turned by rate and drew starts outside the inflated zone (``env/actions=arc`` and
    ``env.start_clearance=contact`` reproduce those results). Pinned so that a change to the
    maths, or to which random numbers are drawn in which order, shows up here."""
    summary = train(composed(*TINY, "env/actions=arc", "env.start_clearance=contact"), tmp_path)
    assert (summary["frames"], summary["updates"], summary["episodes"]) == (1024, 8, 4)
    assert summary["success_rate"] == 0.0
    assert summary["robot_collision_rate"] == 0.75
    assert summary["follower_collision_rate"] == 0.25
    assert summary["mean_steps"] == 17.25
    expected = {
        "mean_return": 0.5076581612229347,
        "mean_path_length_m": 3.0444376915693283,
        "min_robot_clearance_m": 0.025,
        "min_follower_clearance_m": 0.875,
        "mean_abs_hitch_angle_rad": 0.21974919363856316,
        "max_abs_hitch_angle_rad": 0.780897855758667,
    }
    assert {k: summary[k] for k in expected} == pytest.approx(expected, rel=1e-5)


PINNED_RATE = {
    "success_rate": 0.0,
    "safe_success_rate": 0.0,
    "robot_collision_rate": 0.25,
    "follower_collision_rate": 0.25,
    "jackknife_rate": 0.0,
    "mean_return": 3.0368205457925797,
    "mean_steps": 25.75,
    "mean_path_length_m": 4.574998423457146,
    "min_robot_clearance_m": 0.7359772268682718,
    "min_follower_clearance_m": 0.875,
}


def test_tiny_run_with_rate_turns_gives_its_pinned_summary(tmp_path):
    """``debug=tiny`` at seed 0 on the default turn model with ``contact`` starts, pinned the
    same way (a regression pin: these are the numbers of the rate turns as first built)."""
    summary = train(composed(*TINY, "env.start_clearance=contact"), tmp_path)
    pinned = {k: summary[k] for k in PINNED_RATE}
    assert pinned == pytest.approx(PINNED_RATE, rel=1e-5), pinned


# debug=tiny at seed 0 on the defaults, with nearer goals among fewer obstacles: its 16 held-out
# episodes reach goals, hit walls, hurt the follower and time out
PINNED_DEFAULT_RUN = (
    "eval.episodes=16",
    "eval.max_steps=80",
    "env.random.min_goal_distance=3.0",
    "env.random.num_obstacles=[4,8]",
)
PINNED_DEFAULT = {
    "success_rate": 0.3125,
    "safe_success_rate": 0.3125,
    "robot_collision_rate": 0.375,
    "follower_collision_rate": 0.0625,
    "cane_collision_rate": 0.0,
    "jackknife_rate": 0.0,
    "timeout_rate": 0.25,
    "mean_return": 3.2419275222346187,
    "mean_steps": 53.25,
    "mean_path_length_m": 9.524623602628708,
    "spl": 0.3125,
    "mean_time_to_goal_s": 14.5,
    "min_robot_clearance_m": 0.5759979323484004,
    "min_follower_clearance_m": 1.1262901443988085,
}
PINNED_OUTCOMES = [
    "goal", "goal", "robot collision", "follower collision", "timeout", "robot collision",
    "robot collision", "goal", "timeout", "robot collision", "timeout", "robot collision",
    "timeout", "robot collision", "goal", "goal",
]  # fmt: skip


def test_tiny_run_on_the_defaults_gives_its_pinned_summary(tmp_path):
    """A regression pin of the default config (rate turns, ``margin`` starts): the held-out
    summary and each episode's outcome are a pure function of the config and seed."""
    summary = train(composed(*TINY, *PINNED_DEFAULT_RUN), tmp_path)
    pinned = {k: summary[k] for k in PINNED_DEFAULT}
    assert pinned == pytest.approx(PINNED_DEFAULT, rel=1e-5), pinned
    rows = json.loads((tmp_path / "eval.json").read_text())["episodes"]
    assert [r["outcome"] for r in rows] == PINNED_OUTCOMES


def test_n_step_targets_run(tmp_path):
    summary = train(composed(*TINY, "algo.n_steps=3"), tmp_path)
    assert summary["frames"] == 1024


EASY = [
    "env.batch_size=[32]",
    "env.pool_size=32",
    "env.map_size=[75,75]",
    "env.random.num_obstacles=[0,0]",
    "env.random.min_goal_distance=4.0",
    "env.max_steps=80",
    "algo.total_frames=30720",
    "algo.frames_per_batch=512",
    "algo.init_random_frames=2048",
    "algo.batch_size=128",
    "algo.num_updates=16",
    "algo.n_steps=3",
    "algo.lr=1e-3",
    "algo.exploration.annealing_frames=8192",
    "eval.episodes=32",
    "eval.every_frames=0",
    "checkpoint.every_frames=0",
    "checkpoint.save_buffer=false",
    "progress_bar=false",
]


def test_learns_what_a_random_policy_cannot(tmp_path):
    """An open 15 m room, goals 4 m or more away: 16 s of training must beat random actions by far
    (measured: 97% against 12.5%)."""
    from torchrl.envs.utils import RandomPolicy

    from gdrl.evaluation import run_episodes, summarize
    from gdrl.train import build_envs, resolve_device

    cfg = composed(*EASY)
    _, eval_env = build_envs(cfg, resolve_device("cpu"))
    random_success = summarize(
        run_episodes(eval_env, RandomPolicy(eval_env.action_spec), max_steps=80)
    )["success_rate"]
    summary = train(cfg, tmp_path)
    assert summary["success_rate"] >= random_success + 0.4, (summary, random_success)


def test_compile_falls_back_to_the_eager_loss(tmp_path, monkeypatch):
    """compile=true (the default; the learning test above runs it) on a machine where compilation
    fails: a warning, then the eager loss, and the run completes."""

    def broken_compile(module, **kwargs):
        def call(*args):
            raise RuntimeError("no C++ compiler")

        return call

    monkeypatch.setattr(torch, "compile", broken_compile)
    with pytest.warns(RuntimeWarning, match=r"compile=true: torch.compile failed \(no C\+\+"):
        summary = train(composed(*TINY, "compile=true"), tmp_path)
    assert summary["updates"] > 0


def test_resume_continues_the_counters(tmp_path):
    first = tmp_path / "first"
    train(composed(*TINY), first)
    before = load_checkpoint(first / "checkpoint.pt")["state"]
    second = tmp_path / "second"
    summary = train(
        composed(*TINY, "algo.total_frames=2048", f"resume={first / 'checkpoint.pt'}"), second
    )
    after = load_checkpoint(second / "checkpoint.pt")
    assert summary["frames"] == 2048 == after["state"]["frames"]
    assert after["state"]["updates"] > before["updates"]
    assert (
        after["state"]["history"]["frames"][: len(before["history"]["frames"])]
        == before["history"]["frames"]
    )
    stored = after["buffer"]  # the buffer came along: a storage not full is saved as its part
    assert (stored["filled"].batch_size[0] if "filled" in stored else stored["storage"]["_len"]) > 0


@pytest.mark.parametrize(
    "override, error, message",
    [
        ("algo.lr=-1e-4", ConfigError, "algo.lr"),
        ("algo.n_steps=0", ConfigError, "algo.n_steps"),
        ("algo.buffer_size=16", ConfigError, "algo.batch_size"),
        ("algo.frames_per_batch=100", ConfigError, "algo.frames_per_batch"),
        ("algo.target_update.kind=sometimes", ConfigError, "algo.target_update.kind"),
        ("env.frame_stack=0", ValueError, "env.frame_stack"),
        ("model=d3qn", ConfigError, "env.observation"),
        ("env.observation=frames", ConfigError, "env.observation"),  # dueling_mlp reads vectors
        ("optimized_metric=speed", ConfigError, "optimized_metric"),
        ("algo.exploration.annealing_frames=-5", ConfigError, "annealing_frames"),
        ("eval.every_frames=-1", ConfigError, "eval.every_frames"),
        ("eval.max_steps=0", ConfigError, "eval.max_steps"),
        ("checkpoint.every_frames=abc", ConfigError, "checkpoint.every_frames"),
        ("seed=1.5", ConfigError, "seed"),
        ("algo.lr_schedule=step", ConfigError, "algo.lr_schedule"),
        ("eval.select=worst", ConfigError, "eval.select"),
        ("eval.select=best eval.validation_seed=100000", ConfigError, "eval.validation_seed"),
        ("algo.lr_final=2", ConfigError, "algo.lr_final"),
        ("time_limit_min=-1", ConfigError, "time_limit_min"),
        ("eval.select=best eval.validation_episodes=0", ConfigError, "validation_episodes"),
        ("resume=/nowhere/checkpoint.pt", CheckpointError, "does not exist"),
    ],
)
def test_bad_config_stops_before_training(tmp_path, override, error, message):
    with pytest.raises(error, match=message):
        train(composed(*TINY, *override.split()), tmp_path)
    assert not (tmp_path / "checkpoint.pt").exists()


def test_the_vector_network_reads_a_vector_kind_that_extends_it(tmp_path):
    """A kind registered on top of ``vector`` (longer observations) trains the same network,
    built for its own size."""
    from gdrl.envs.factory import make_env
    from gdrl.loading import load_trained

    train(composed(*TINY, "env.observation=vector_clearance"), tmp_path)
    trained = load_trained(tmp_path / "checkpoint.pt")
    env = make_env(trained.config, batch_size=[2], pool_size=2)
    plain = make_env(trained.config, batch_size=[2], pool_size=2, observation="vector")
    size = env.observation_spec["observation"].shape[-1]
    assert size > plain.observation_spec["observation"].shape[-1]
    first = next(m for m in trained.actor.modules() if isinstance(m, torch.nn.Linear))
    assert first.in_features == size
    assert trained.actor(env.reset())["action_value"].shape == (2, env.n_actions)


def test_the_cosine_schedule_ends_at_lr_final_and_is_checkpointed(tmp_path):
    from gdrl.agent import total_updates

    cfg = composed(*TINY, "algo.lr_schedule=cosine", "algo.lr_final=0.25")
    train(cfg, tmp_path)
    payload = load_checkpoint(tmp_path / "checkpoint.pt")
    updates = payload["state"]["updates"]
    assert updates == total_updates(cfg.algo) > 0  # the schedule's length is exact
    assert payload["scheduler"]["last_epoch"] == updates
    lr = payload["optimizer"]["param_groups"][0]["lr"]
    assert lr == pytest.approx(0.25 * cfg.algo.lr, rel=1e-6)


def test_select_best_ends_with_the_validated_snapshot_and_checkpoints_it(tmp_path):
    cfg = composed(*TINY, "eval.select=best", "eval.select_every_frames=256")
    summary = train(cfg, tmp_path)
    curve = summary["validation_curve"]
    assert [frames for frames, _ in curve] == [256, 512, 768, 1024]
    assert summary["selected_validation_score"] == max(score for _, score in curve)
    assert summary["selected_frames"] == next(f for f, v in curve if v == max(v for _, v in curve))
    selection = load_checkpoint(tmp_path / "checkpoint.pt")["selection"]
    assert selection["frames"] == summary["selected_frames"] and selection["weights"]


def test_the_validation_set_has_its_own_size(tmp_path, monkeypatch):
    import gdrl.training.selection as selection

    asked, built = [], []

    def recording(cfg, *, episodes, **kwargs):
        asked.append(episodes)
        built.append(make_episode_set_env(cfg, episodes=episodes, **kwargs))
        return built[-1]

    make_episode_set_env = selection.make_episode_set_env
    monkeypatch.setattr(selection, "make_episode_set_env", recording)
    cfg = composed(*TINY, "eval.select=best", "eval.validation_episodes=3")
    summary = train(cfg, tmp_path)
    assert asked == [3] and summary["episodes"] == cfg.eval.episodes != 3
    assert [tuple(env.batch_size) for env in built] == [(3,)]  # 3 worlds, one an episode
    assert all(round(score * 3) == score * 3 for _, score in summary["validation_curve"])


def test_a_time_limit_ends_the_run_as_a_finished_one(tmp_path):
    cfg = composed(*TINY, "time_limit_min=1e-6")  # reached after the first batch
    summary = train(cfg, tmp_path)
    assert summary["frames"] == cfg.algo.frames_per_batch < cfg.algo.total_frames
    assert summary["time_limit_reached"] is True
    assert f"{summary['frames']} (time_limit_min reached)" in summary_table(summary, 1.0)
    assert summary["selected_frames"] == summary["frames"]  # the stop's weights were validated
    assert (tmp_path / "eval.json").is_file()  # evaluated as at the end of its frames
    checkpoint = tmp_path / "checkpoint.pt"
    assert load_checkpoint(checkpoint)["state"]["frames"] == summary["frames"]
    # resumed, it trains on to algo.total_frames; a limit it does not reach is recorded too
    resumed = train(composed(*TINY, "time_limit_min=60", f"resume={checkpoint}"), tmp_path / "b")
    assert resumed["frames"] == cfg.algo.total_frames and resumed["time_limit_reached"] is False
    assert resumed["updates"] > summary["updates"]


def test_the_ablation_trains_both_rewards_as_the_corridor_reference():
    corridor = composed("experiment=corridor")
    for reward in ("robot_only", "paper"):
        cfg = composed("experiment=ablation_follower", f"reward={reward}")
        assert cfg.reward.name == reward and cfg.variant is None
        assert cfg.env == corridor.env and cfg.algo == corridor.algo
        assert cfg.eval.validation_episodes == corridor.eval.validation_episodes == 256
        assert cfg.optimized_metric == corridor.optimized_metric == "safe_success_rate"
    assert composed("eval.episodes=32").eval.validation_episodes == 32  # the default follows


def test_checkpoint_of_another_model_is_refused(tmp_path):
    train(composed(*TINY), tmp_path / "a")
    with pytest.raises(CheckpointError, match="does not match"):
        train(
            composed(*TINY, "env/actions=lattice", f"resume={tmp_path / 'a' / 'checkpoint.pt'}"),
            tmp_path / "b",
        )


def test_misspelt_keys_and_options_are_hydra_errors():
    with pytest.raises(Exception, match="lrr"):
        composed("algo.lrr=0.1")
    with pytest.raises(Exception, match="d3qn_fastest"):
        composed("algo=d3qn_fastest")


def test_cli_smoke_run(tmp_path):
    out = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, "-m", "gdrl.train", f"hydra.run.dir={out}", *TINY],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert (out / "eval.json").is_file() and (out / "checkpoint.pt").is_file()


@pytest.mark.parametrize("model, observation", [("dueling_mlp", "vector"), ("d3qn", "frames")])
def test_same_agent_trains_on_highway_env(tmp_path, model, observation):
    cfg = composed(
        "env=highway",
        f"model={model}",
        f"env.observation={observation}",
        "env.batch_size=[2]",
        "algo.total_frames=64",
        "algo.frames_per_batch=32",
        "algo.init_random_frames=32",
        "algo.batch_size=16",
        "algo.num_updates=1",
        "eval.episodes=1",
        "eval.max_steps=5",
        "progress_bar=false",
    )
    summary = train(cfg, tmp_path)
    assert summary["frames"] == 64 and summary["scenario"] == "highway-fast-v0"
    assert (tmp_path / "checkpoint.pt").is_file()


def test_ablation_multirun_through_joblib(tmp_path):
    """experiment=ablation_follower: both rewards x seeds, corridor scenario, in parallel jobs."""
    sweep = tmp_path / "sweep"
    tiny = [*TINY, "eval.every_frames=0"]
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "gdrl.train",
            "-m",
            "experiment=ablation_follower",
            "seed=0,1",
            "hydra/launcher=joblib",
            f"hydra.sweep.dir={sweep}",
            *tiny,
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    runs = sorted(p for p in sweep.iterdir() if p.is_dir())
    seen = set()
    for run in runs:
        summary = json.loads((run / "eval.json").read_text())["summary"]
        assert summary["scenario"] == "corridor"
        seen.add(summary["reward"])
    assert len(runs) == 4 and seen == {"paper", "robot_only"}
    from gdrl.report import write_report

    report = write_report(sweep).read_text()
    assert "4 of 4 runs intact" in report and (sweep / "report_reward.png").is_file()
    # Fig. 6: both variants drawn on the same held-out episodes
    assert "## Trajectories (cf. Fig. 6)" in report
    assert (sweep / "report_trajectories.png").is_file()
    for variant in ("paper", "robot_only"):
        rates = [
            json.loads((r / "eval.json").read_text())["summary"]["success_rate"]
            for r in runs
            if json.loads((r / "eval.json").read_text())["summary"]["reward"] == variant
        ]
        assert f"{sum(rates) / len(rates):.3f}" in report


def test_a_resumed_checkpoint_names_no_other_part_of_the_buffer(tmp_path):
    """The buffer's parts a file holds are the storage, sampler and writer: any other name (an
    attribute of the buffer to call) is refused, naming the file."""
    import torch

    train(composed(*TINY), tmp_path / "a")
    payload = load_checkpoint(tmp_path / "a" / "checkpoint.pt")
    payload["buffer"]["_transform"] = {}
    odd = tmp_path / "odd.pt"
    torch.save(payload, odd)
    with pytest.raises(CheckpointError, match="its buffer has an unknown part '_transform'"):
        train(composed(*TINY, f"resume={odd}"), tmp_path / "b")

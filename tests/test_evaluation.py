"""Evaluation metrics on hand-made episodes with known answers, and the evaluate CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from tensordict import TensorDict

import gdrl
from gdrl.evaluation import run_episodes, summarize
from tests.conftest import TINY, composed, write_ros_map


def faster(td):
    """Always FASTER: 0.12 m in the first step (0.12 -> 0.24 m/s), then 0.18 m per step."""
    td.set("action", torch.full(td.batch_size, 3, dtype=torch.long, device=td.device))
    return td


def room(tmp_path, wall_x: float | None = None):
    img = np.zeros((100, 100), dtype=bool)  # 10 m x 10 m at 0.1 m, top row first
    img[[0, -1], :] = True
    img[:, [0, -1]] = True
    if wall_x is not None:
        img[20:80, round(wall_x / 0.1) :] = True
    return write_ros_map(tmp_path, img, resolution=0.1)


def test_collision_at_the_known_step(tmp_path):
    # The robot's front edge (0.35 m ahead of its centre) starts 1.0 m from a wall: after k steps
    # it has moved 0.12 + 0.18 (k - 1) m, which first reaches 1.0 m at k = 6 (1.02 m).
    path = room(tmp_path, wall_x=6.0)
    env = gdrl.GuideDogEnv(
        batch_size=[1],
        scenario="map",
        map_file=path,
        start=[6.0 - 0.35 - 1.0, 5.05, 0.0],
        goal=[2.0, 5.05],
    )
    (result,) = run_episodes(env, faster, max_steps=50)
    assert result.robot_collision and not result.success and not result.timeout
    assert result.steps == 6
    assert result.path_length_m == pytest.approx(0.12 + 0.18 * 5, abs=1e-4)
    assert result.time_to_goal_s is None and result.spl == 0.0
    assert result.min_robot_clearance_m == 0.0
    assert result.max_abs_hitch_angle_rad == pytest.approx(0.0, abs=1e-6)  # straight driving
    assert result.follower_contact_step is None and not result.follower_collision


def test_success_time_path_length_and_spl(tmp_path):
    # Goal 5 m straight ahead, reached within 0.5 m: 0.12 + 0.18 (k - 1) >= 4.5 first at k = 26.
    path = room(tmp_path)
    env = gdrl.GuideDogEnv(
        batch_size=[1], scenario="map", map_file=path, start=[2.55, 5.05, 0.0], goal=[7.55, 5.05]
    )
    (result,) = run_episodes(env, faster, max_steps=100)
    assert result.success and not result.robot_collision and not result.follower_collision
    assert result.steps == 26 and result.time_to_goal_s == pytest.approx(13.0)
    assert result.path_length_m == pytest.approx(0.12 + 0.18 * 25, abs=1e-4)
    assert result.shortest_path_m == pytest.approx(5.0, abs=1e-6)
    assert result.spl == pytest.approx(1.0)  # it drove no further than the planned path
    # the follower's rim starts 0.35 m from the left wall (cells x < 0.1 m); within a cell
    assert result.min_follower_clearance_m == pytest.approx(0.35, abs=0.05)
    summary = summarize([result])
    assert summary["success_rate"] == 1.0 and summary["mean_time_to_goal_s"] == pytest.approx(13.0)


def test_summary_rates_and_time_to_goal_over_successes_only(tmp_path):
    path = room(tmp_path, wall_x=6.0)
    crash = gdrl.GuideDogEnv(
        batch_size=[1], scenario="map", map_file=path, start=[4.65, 5.05, 0.0], goal=[2.0, 5.05]
    )
    free = gdrl.GuideDogEnv(
        batch_size=[1],
        scenario="map",
        map_file=room(tmp_path / "..", None),
        start=[2.55, 5.05, 0.0],
        goal=[7.55, 5.05],
    )
    results = run_episodes(crash, faster, max_steps=50) + run_episodes(free, faster, max_steps=100)
    summary = summarize(results)
    assert summary["episodes"] == 2
    assert summary["success_rate"] == 0.5 and summary["robot_collision_rate"] == 0.5
    assert summary["safe_success_rate"] == 0.5  # the success had no follower contact
    results[1].follower_collision, results[1].follower_contact_step = True, 3
    assert summarize(results)["safe_success_rate"] == 0.0  # a goal with the follower hit
    assert summary["mean_time_to_goal_s"] == pytest.approx(13.0)
    assert summary["spl"] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="no episodes"):
        summarize([])


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    from gdrl.train import train

    out = tmp_path_factory.mktemp("run")
    train(composed(*TINY), out)
    return out / "checkpoint.pt"


def test_evaluate_cli_on_another_scenario(tmp_path, checkpoint):
    out = tmp_path / "eval"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "gdrl.evaluate",
            f"checkpoint={checkpoint}",
            "eval.episodes=3",
            "env.scenario=corridor",
            "variant=my agent",
            f"hydra.run.dir={out}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert "success_rate" in result.stdout
    written = json.loads((out / "eval.json").read_text())
    assert written["summary"]["episodes"] == 3 and len(written["episodes"]) == 3
    assert written["summary"]["env_overrides"] == ["env.scenario=corridor"]
    assert written["summary"]["variant"] == "my agent"  # the label gdrl.report shows
    assert (out / "trajectories.png").is_file()


def test_evaluate_on_a_ros_map_with_fixed_start_and_goal(tmp_path, checkpoint):
    from gdrl.evaluate import evaluate_checkpoint

    path = room(tmp_path)
    summary = evaluate_checkpoint(
        checkpoint,
        tmp_path / "eval",
        episodes=2,
        env_overrides=[
            "env.scenario=map",
            f"env.map_file={path}",
            "env.start=[2.55,5.05,0.0]",
            "env.goal=[7.55,5.05]",
        ],
    )
    assert summary["episodes"] == 2


def test_a_shielded_evaluation_names_its_shield_and_counts_its_interventions(tmp_path, checkpoint):
    from functools import partial

    from gdrl.evaluate import evaluate_checkpoint
    from gdrl.shield import Shield

    plain = evaluate_checkpoint(checkpoint, tmp_path / "plain", episodes=2, max_steps=12)
    assert "shield_interventions_per_episode" not in plain and "shield" not in plain
    shield = partial(Shield.for_policy, knows="map", horizon=3)
    summary = evaluate_checkpoint(checkpoint, tmp_path, episodes=2, max_steps=12, shield=shield)
    assert summary["shield"] == "map" and summary["shield_horizon_steps"] == 3
    assert summary["variant"] == plain["variant"] + " + map shield"
    rows = json.loads((tmp_path / "eval.json").read_text())["episodes"]
    counts = [r["shield_interventions"] for r in rows]
    assert all(
        isinstance(c, int) and 0 <= c <= r["steps"] for c, r in zip(counts, rows, strict=True)
    )
    assert summary["shield_interventions_per_episode"] == pytest.approx(np.mean(counts))


def test_evaluate_animates_chosen_episodes(tmp_path, checkpoint):
    from PIL import Image

    from gdrl.evaluate import evaluate_checkpoint

    evaluate_checkpoint(checkpoint, tmp_path, episodes=2, max_steps=12, animate=[1])
    steps = json.loads((tmp_path / "eval.json").read_text())["episodes"][1]["steps"]
    with Image.open(tmp_path / "episode_1.gif") as gif:
        assert gif.n_frames == steps + 1  # the start and one frame per step
    assert not (tmp_path / "episode_0.gif").exists()


def test_evaluate_bad_input(tmp_path, checkpoint):
    from gdrl.checkpoint import CheckpointError
    from gdrl.evaluate import evaluate_checkpoint

    with pytest.raises(CheckpointError, match="does not exist"):
        evaluate_checkpoint(tmp_path / "missing.pt", tmp_path)
    with pytest.raises(ValueError, match="env.scenarioo"):
        evaluate_checkpoint(checkpoint, tmp_path, env_overrides=["env.scenarioo=corridor"])
    with pytest.raises(ValueError, match="episodes"):
        evaluate_checkpoint(checkpoint, tmp_path, episodes=0)
    with pytest.raises(ValueError, match="eval.animate"):
        evaluate_checkpoint(checkpoint, tmp_path, episodes=2, animate=[5])
    with pytest.raises(ValueError, match="animation_format"):
        evaluate_checkpoint(checkpoint, tmp_path, episodes=2, animate=[0], animation_format="avi")


def test_a_checkpoint_that_does_not_fit_is_one_line_and_exit_code_2(tmp_path, checkpoint):
    """Wrong shapes, another network and a config gdrl cannot read: each one line naming the
    file; through the CLI, ``error: ...`` and exit code 2, for a hostile pickle too."""
    import torch

    from gdrl.checkpoint import CheckpointError, load_checkpoint
    from gdrl.evaluate import evaluate_checkpoint

    payload = load_checkpoint(checkpoint, key="checkpoint")
    name = next(k for k, v in payload["loss"].items() if v.dim() == 2)
    cases = {
        "shape": {**payload, "loss": {**payload["loss"], name: torch.zeros(3, 3)}},
        "network": {**payload, "loss": {"other.weight": torch.zeros(2)}},
        "config": {**payload, "config": {**payload["config"], "env": {"beams_": 3}}},
    }
    for case, content in cases.items():
        path = tmp_path / f"{case}.pt"
        torch.save(content, path)
        with pytest.raises(CheckpointError, match=str(path)) as err:
            evaluate_checkpoint(path, tmp_path / case, episodes=2, plot_episodes=0)
        assert "\n" not in str(err.value), case
    hostile = tmp_path / "hostile.pt"
    torch.save({**payload, "config": _Spawns(tmp_path / "ran")}, hostile)
    for path in (tmp_path / "network.pt", hostile):
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "gdrl.evaluate",
                f"checkpoint={path}",
                f"hydra.run.dir={tmp_path / 'cli'}",
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert result.returncode == 2, result.stderr
        assert result.stderr.startswith("error: ") and str(path) in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not (tmp_path / "ran").exists()


class _Spawns:
    """Unpickling it would run a shell command that creates ``marker``."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        import os

        return (os.system, (f"touch {self.marker}",))


def test_checkpoints_of_earlier_versions_keep_their_meaning(tmp_path, checkpoint):
    """A run config without the turn model or the jackknife settings (gdrl before rate turns)
    is evaluated as it was trained: arcs, no jackknife term, no episode end on it; and the new
    keys can still be overridden."""
    import torch

    from gdrl.evaluate import evaluate_checkpoint, with_current_schema

    payload = torch.load(checkpoint, weights_only=False)
    config = payload["config"]
    del config["env"]["actions"]["turn_model"], config["env"]["actions"]["turn_rate"]
    for key in ("max_turn_rate", "max_angular_accel", "max_hitch_angle"):
        del config["env"]["robot"][key]
    del config["reward"]["terminate_on_jackknife"], config["reward"]["weights"]["jackknife"]
    old = tmp_path / "old.pt"
    torch.save(payload, old)
    from omegaconf import OmegaConf

    upgraded = with_current_schema(OmegaConf.create(config))
    assert upgraded.env.actions.turn_model == "arc" and upgraded.env.robot.max_hitch_angle == 1.35
    assert upgraded.reward.weights.jackknife == 0 and not upgraded.reward.terminate_on_jackknife
    summary = evaluate_checkpoint(old, tmp_path / "a", episodes=2, plot_episodes=0)
    assert summary["episodes"] == 2
    rate = evaluate_checkpoint(
        old,
        tmp_path / "b",
        episodes=2,
        plot_episodes=0,
        env_overrides=["env.actions.turn_model=rate"],
    )
    assert rate["episodes"] == 2


def test_an_agent_is_named_by_its_variant_or_by_what_it_trained_on():
    from gdrl.evaluate import agent_variant

    trained = {"env": {"scenario": "corridor"}, "reward": {"name": "paper"}}
    assert agent_variant(trained) == "D3QN paper (corridor-trained)"
    assert agent_variant({**trained, "variant": None}) == "D3QN paper (corridor-trained)"
    assert agent_variant({**trained, "variant": "corridor reference"}) == "corridor reference"


def test_a_baseline_is_evaluated_like_an_agent(tmp_path):
    """policy=pursuit with no checkpoint: the same eval.json, with the decision time per step;
    the pursuit's actions are those of the scripted policy it has always been."""
    import torch

    from gdrl.baselines import PursuitPolicy
    from gdrl.evaluate import evaluate_policy

    cfg = composed("policy=pursuit", "env.lidar.compile=false", config_name="evaluate")
    summary = evaluate_policy(cfg, tmp_path, episodes=4, max_steps=60, plot_episodes=2)
    written = json.loads((tmp_path / "eval.json").read_text())
    assert written["summary"]["policy"] == "pursuit" and len(written["episodes"]) == 4
    assert summary["decision_ms_per_step"] > 0
    # turn towards the target (left of the heading), otherwise FASTER
    td = TensorDict(
        {
            "robot_pose": torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
            "local_target": torch.tensor([[1.0, 1.0], [1.0, -1.0], [2.0, 0.1]]),
        },
        batch_size=[3],
    )
    meta = gdrl.GuideDogEnv(batch_size=[1], pool_size=1, lidar={"compile": False}).action_set
    assert PursuitPolicy(meta)(td)["action"].tolist() == [0, 2, 3]  # LEFT, RIGHT, FASTER


def test_evaluate_needs_a_checkpoint_or_a_policy(tmp_path):
    for extra in ([], ["policy=pursuit", "checkpoint=x.pt"]):
        result = subprocess.run(
            [sys.executable, "-m", "gdrl.evaluate", f"hydra.run.dir={tmp_path}", *extra],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert result.returncode != 0 and "checkpoint=PATH" in result.stderr, extra

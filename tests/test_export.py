"""From checkpoint to robot: load_policy, ONNX and torch.export graphs, their sidecar, the
numpy runtime (gdrl.deploy) against the env, and bad input."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import RandomPolicy

import gdrl
from gdrl.checkpoint import CheckpointError
from gdrl.deploy import Commander, GuidePolicy, ObservationBuilder, resample_scan
from gdrl.envs.factory import guide_dog_env, make_env
from gdrl.export import export_policy
from gdrl.export.card import action_card, env_card
from gdrl.loading import load_trained
from gdrl.train import train
from tests.conftest import TINY, composed

AGENTS = {
    "vector": (*TINY, "env.observed_targets=2"),
    "frames": (*TINY, "experiment=paper", "algo.total_frames=512"),
    "history": (*TINY, "env.observation_history=2"),
}


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    out = {}
    for name, overrides in AGENTS.items():
        run = tmp_path_factory.mktemp(name)
        train(composed(*overrides), run)
        out[name] = run / "checkpoint.pt"
    return out


@pytest.fixture(scope="module")
def exported(checkpoints, tmp_path_factory):
    folder = tmp_path_factory.mktemp("exported")
    return {
        name: export_policy(path, folder / f"{name}.onnx", format="onnx")
        for name, path in checkpoints.items()
    }


def observations(trained, count=1024):
    """``count`` observations of the agent's own env, driven by random actions."""
    worlds = 64
    env = make_env(trained.config, batch_size=[worlds], pool_size=worlds)
    rollout = env.rollout(count // worlds, RandomPolicy(env.action_spec), break_when_any_done=False)
    key = trained.actor.in_keys[0]
    return rollout[key].reshape(count, *rollout[key].shape[2:])


def robot_frame(pose, points):
    """World ``points`` ``(B, K, 2)`` in the frame of robots at ``pose`` ``(B, 3)``."""
    delta = points - pose[:, None, :2]
    cos, sin = torch.cos(pose[:, 2:3]), torch.sin(pose[:, 2:3])
    x, y = delta[..., 0], delta[..., 1]
    return torch.stack((cos * x + sin * y, -sin * x + cos * y), dim=-1)


@pytest.mark.parametrize("name", ["vector", "frames"])
def test_onnx_and_torch_give_the_same_greedy_actions(checkpoints, exported, name):
    trained = load_trained(checkpoints[name])
    obs = observations(trained)
    with torch.no_grad():
        out = trained.actor(
            trained.env.observation_spec.zero()
            .expand(len(obs))
            .clone()
            .set(trained.actor.in_keys[0], obs)
        )
    policy = GuidePolicy(exported[name])
    action, q = policy.q_values(obs.numpy())
    assert action.dtype == np.int64 and action.shape == (1024,)
    np.testing.assert_allclose(q, out["action_value"].numpy(), rtol=1e-4, atol=1e-5)
    assert (action == out["action"].numpy()).all()


def test_torch_export_program_matches_the_actor(checkpoints, tmp_path):
    path = export_policy(checkpoints["vector"], tmp_path / "policy.pt2", format="pt2")
    program = torch.export.load(path)
    trained = load_trained(checkpoints["vector"])
    obs = observations(trained, 256)
    action, q = program.module()(obs)
    with torch.no_grad():
        expected = trained.actor(
            trained.env.observation_spec.zero().expand(256).clone().set("observation", obs)
        )
    assert torch.equal(action, expected["action"])
    torch.testing.assert_close(q, expected["action_value"])
    assert json.loads((tmp_path / "policy.pt2.json").read_text())["format"] == "pt2"


def test_the_sidecar_describes_the_input_and_actions(checkpoints, exported):
    card = json.loads(exported["vector"].with_name("vector.onnx.json").read_text())
    env = guide_dog_env(load_trained(checkpoints["vector"]).env)
    size = sum(part["size"] for part in card["observation"]["layout"])
    assert card["input"] == {"name": "observation", "shape": ["batch", size], "dtype": "float32"}
    assert size == 64 + 7 + 3  # two observed targets
    assert card["lidar"]["angles_rad"] == pytest.approx(env.beams.tolist())
    assert card["actions"]["names"] == ["LEFT", "IDLE", "RIGHT", "FASTER", "SLOWER"]
    assert card["actions"]["target_speeds_m_s"] == pytest.approx([0.12, 0.24, 0.36])
    assert card["gdrl_version"] == gdrl.__version__
    frames = json.loads(exported["frames"].with_name("frames.onnx.json").read_text())
    assert frames["input"] == {
        "name": "pixels_stack",
        "shape": ["batch", 4, 64, 64],
        "dtype": "uint8",
    }


def test_load_policy_is_the_greedy_actor(checkpoints):
    actor = gdrl.load_policy(checkpoints["vector"])
    env = make_env(load_trained(checkpoints["vector"]).config, batch_size=[8], pool_size=8)
    td = actor(env.reset())
    q = td["action_value"]
    assert torch.equal(td["action"], q.argmax(-1))
    assert torch.equal(actor(td.clone())["action"], td["action"])  # no exploration in it


@pytest.mark.parametrize("targets, kind", [(1, "vector"), (2, "vector"), (1, "vector_clearance")])
def test_the_runtime_builds_the_env_observation(tmp_path, targets, kind):
    env = make_env(
        batch_size=[64],
        pool_size=64,
        observed_targets=targets,
        observation=kind,
        cane_sensor={"noise_std": 0.0},
    )
    builder = ObservationBuilder(env_card(env))  # the sidecar's own description of the env
    td = env.rollout(20, RandomPolicy(env.action_spec), break_when_any_done=False)[:, -1]
    pose = td["robot_pose"]
    index = torch.minimum(
        td["target_index"] + torch.arange(targets), env.pool.num_targets[td["episode_index"]] - 1
    )
    local = robot_frame(pose, env.pool.targets[td["episode_index"], index])  # (B, K, 2)
    built = builder.build(
        td["lidar_ranges"].numpy(),
        td["hitch_angle"][:, 0].numpy(),
        td["speed"][:, 0].numpy(),
        td["turn_rate"][:, 0].numpy(),
        local.numpy(),
    )
    np.testing.assert_allclose(built, td["observation"].numpy(), atol=2e-6)


@pytest.mark.parametrize(
    "actions",
    [
        {"turn_model": "rate"},
        {"turn_model": "arc"},
        {"target_speeds": [0.0, 0.12, 0.24, 0.36], "turn_at_rest": False},  # env/actions=stop
        {"target_speeds": [0.0, 0.12, 0.24, 0.36], "turn_at_rest": True},
    ],
)
def test_the_commander_gives_the_env_commands(actions):
    env = make_env(batch_size=[1], pool_size=1, actions=actions)
    commander = Commander({"actions": action_card(env)})
    rng = np.random.default_rng(0)
    levels = len(env.target_speeds)
    for _ in range(100):
        level, speed, rate, action = (
            rng.integers(levels),
            rng.uniform(0, 0.36),
            rng.uniform(-0.6, 0.6),
            rng.integers(5),
        )
        commander.level = int(level)
        got = commander.command(int(action), speed, rate)
        want = env.commands(
            torch.tensor([level]),
            torch.tensor([speed]),
            torch.tensor([rate]),
            torch.tensor([action]),
        )
        assert got.speed_level == int(want[0])
        assert got.speed == pytest.approx(float(want[1]), abs=1e-6)
        assert got.turn_rate == pytest.approx(float(want[2]), abs=1e-6)


def test_resample_scan_known_answers():
    beams = np.arange(8) * (2 * math.pi / 8)
    # the same angles: the same ranges
    ranges = np.arange(1.0, 9.0)
    np.testing.assert_allclose(resample_scan(ranges, 0.0, 2 * math.pi / 8, beams, 10.0), ranges)
    # a 720-ray LaserScan from -pi, all 5 m but one 1.2 m return at 0.3 rad: the beam at 0 rad
    # (the nearer of 0 and 0.785) keeps that nearest return; the rest clip to 4 m
    scan = np.full(720, 5.0)
    inc = 2 * math.pi / 720
    scan[round((0.3 + math.pi) / inc)] = 1.2
    scan[10] = np.inf  # no return: max range
    out = resample_scan(scan, -math.pi, inc, beams, 4.0)
    assert out[0] == pytest.approx(1.2) and (out[1:] == 4.0).all()
    # a coarser scan: each beam takes the nearest ray
    out = resample_scan([1.0, 2.0], 0.0, math.pi, beams, 10.0)
    assert out.tolist() == [1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0, 1.0]


def test_the_runtime_decides_from_a_laser_scan(checkpoints, exported):
    """The runtime's decision is the torch actor's greedy action on the same observation, and
    its command is the env's for that action from the measured speed and turn rate."""
    policy = GuidePolicy(exported["vector"])
    level = policy.commander.level
    scan = np.full(360, 3.0)
    decision = policy.act(
        scan,
        angle_min=-math.pi,
        angle_increment=math.radians(1.0),
        hitch_angle=0.1,
        speed=0.12,
        turn_rate=1.2,
        targets=[[2.0, 0.5]],
    )
    assert decision.q_values.shape == (5,) and decision.observation.shape == (74,)
    actor = gdrl.load_policy(checkpoints["vector"])
    seen = TensorDict({"observation": torch.as_tensor(decision.observation)[None]}, [1])
    torch_q = actor(seen)["action_value"][0]
    np.testing.assert_allclose(decision.q_values, torch_q.detach().numpy(), rtol=1e-5, atol=1e-5)
    assert decision.action == int(torch_q.argmax()) == int(np.argmax(decision.q_values))
    assert decision.name == policy.commander.names[decision.action]
    env = make_env(load_trained(checkpoints["vector"]).config, batch_size=[1], pool_size=1)
    want = env.commands(
        torch.tensor([level]), torch.tensor([0.12]), torch.tensor([1.2]),
        torch.tensor([decision.action]),
    )  # fmt: skip
    assert decision.speed_level == int(want[0])
    assert decision.speed == pytest.approx(float(want[1]), abs=1e-6)
    assert decision.turn_rate == pytest.approx(float(want[2]), abs=1e-6)
    # a LaserScan message as ROS gives it: the same decision
    msg = SimpleNamespace(
        ranges=scan,
        angle_min=-math.pi,
        angle_increment=math.radians(1.0),
        range_min=0.1,
        range_max=30.0,
    )
    again = policy.act(msg, hitch_angle=0.1, speed=0.12, turn_rate=1.2, targets=[[2.0, 0.5]])
    np.testing.assert_array_equal(again.observation, decision.observation)
    with pytest.raises(ValueError, match="lidar_ranges: expected 64"):
        policy.act(scan, hitch_angle=0.0, speed=0.0, turn_rate=0.0, targets=[2.0, 0.0])
    with pytest.raises(ValueError, match="targets"):
        policy.act(scan[:64], hitch_angle=0.0, speed=0.0, turn_rate=0.0, targets=[2.0, 0.0, 1.0])


def test_deploy_runs_where_torch_cannot_be_imported(exported):
    script = f"""
import sys, importlib.abc
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split('.')[0] in ('torch', 'torchrl', 'tensordict', 'hydra', 'omegaconf'):
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Block())
import numpy as np
from gdrl.deploy import GuidePolicy
policy = GuidePolicy({str(exported["vector"])!r})
d = policy.act(np.full(64, 2.0), hitch_angle=0.0, speed=0.0, turn_rate=0.0, targets=[3.0, 0.0])
assert 'torch' not in sys.modules
print(d.name, d.speed, d.turn_rate)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[0] in ("LEFT", "IDLE", "RIGHT", "FASTER", "SLOWER")


def test_bad_input_names_the_key_or_file(checkpoints, tmp_path):
    with pytest.raises(CheckpointError, match="nowhere"):
        export_policy(tmp_path / "nowhere.pt", tmp_path / "p.onnx")
    with pytest.raises(ValueError, match="format: unknown export format 'tflite'"):
        export_policy(checkpoints["vector"], tmp_path / "p.tflite", format="tflite")
    with pytest.raises(FileNotFoundError, match="missing.onnx"):
        GuidePolicy(tmp_path / "missing.onnx")
    (tmp_path / "lonely.onnx").write_bytes(b"")
    with pytest.raises(FileNotFoundError, match="sidecar"):
        GuidePolicy(tmp_path / "lonely.onnx")


def test_export_cli(checkpoints, tmp_path):
    out = tmp_path / "cli.onnx"
    cmd = [
        sys.executable,
        "-m",
        "gdrl.export",
        f"checkpoint={checkpoints['vector']}",
        f"output={out}",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert out.is_file() and (tmp_path / "cli.onnx.json").is_file()


def test_the_runtime_stacks_its_history_oldest_first(checkpoints, exported):
    """``observation_history=2``: the runtime's first input is its first observation twice, the
    next (first, second), a reset starts again (the env's own stacking, oldest first, is
    tests/test_crowd_agent.py's); the Q-values are the torch actor's on them."""
    policy = GuidePolicy(exported["history"])
    readings = {"hitch_angle": 0.1, "speed": 0.12, "turn_rate": 0.0, "targets": [[2.0, 0.5]]}
    first = policy.act(np.full(64, 3.0), **readings).observation
    second = policy.act(np.full(64, 2.0), **readings).observation
    half = first.shape[-1] // 2
    np.testing.assert_array_equal(first[:half], first[half:])
    np.testing.assert_array_equal(second[:half], first[half:])
    assert not np.array_equal(second[half:], first[half:])
    policy.reset()
    np.testing.assert_array_equal(
        policy.act(np.full(64, 2.0), **readings).observation[:half], second[half:]
    )
    actor = gdrl.load_policy(checkpoints["history"])
    assert actor.in_keys == ["observation_stack"]
    seen = TensorDict({"observation_stack": torch.as_tensor(second)[None]}, [1])
    _, q = policy.q_values(second[None])
    torch_q = actor(seen)["action_value"][0].detach().numpy()
    np.testing.assert_allclose(q[0], torch_q, rtol=1e-5, atol=1e-5)


def test_the_runtime_builds_the_pedestrian_observation():
    env = make_env(
        batch_size=[16],
        pool_size=16,
        observation="vector_pedestrians",
        pedestrians={"count": 5},
        cane_sensor={"noise_std": 0.0},
        lidar={"compile": False},
    )
    td = env.rollout(6, RandomPolicy(env.action_spec), break_when_any_done=False)[:, -1]
    # the people in the robot's frame from the world's ground truth, rotated here by hand
    pose, speed = td["next", "robot_pose"], td["next", "speed"]
    heading = torch.stack((torch.cos(pose[:, 2]), torch.sin(pose[:, 2])), -1)
    closing = td["next", "pedestrian_velocity"] - (speed * heading).unsqueeze(1)
    still = torch.cat((torch.zeros_like(pose[:, :2]), pose[:, 2:]), -1)
    people = torch.cat(
        (robot_frame(pose, td["next", "pedestrian_pose"][..., :2]), robot_frame(still, closing)),
        dim=-1,
    )  # (B, N, 4)
    local = robot_frame(td["next", "robot_pose"], td["next", "local_target"].unsqueeze(1))
    built = ObservationBuilder(env_card(env)).build(
        td["next", "lidar_ranges"].numpy(),
        td["next", "hitch_angle"][:, 0].numpy(),
        td["next", "speed"][:, 0].numpy(),
        td["next", "turn_rate"][:, 0].numpy(),
        local.numpy(),
        people.numpy(),
    )
    # worlds that ended at the last step were reset since: the crowd's state is a new episode's
    going = ~td["next", "done"][:, 0].numpy()
    assert going.sum() >= 8
    np.testing.assert_allclose(built[going], td["next", "observation"].numpy()[going], atol=2e-6)


def _broken(card, key, value):
    """``card`` with the dotted ``key`` (numbers index lists) set to ``value`` (``...``
    deletes it)."""
    import copy

    card = copy.deepcopy(card)
    *parents, last = [int(k) if k.lstrip("-").isdigit() else k for k in key.split(".")]
    node = card
    for part in parents:
        node = node[part]
    if value is ...:
        del node[last]
    else:
        node[last] = value
    return card


@pytest.mark.parametrize(
    "key, value, says",
    [
        ("format", "exe", "'format' must be onnx or pt2"),
        ("input", ..., "'input' is missing"),
        ("input.shape", ["batch", -3], "'input.shape' must be"),
        ("input.dtype", "object", "'input' needs a 'name' and a 'dtype'"),
        ("actions.names", [], "'actions.names' must be a list of 1 to 64"),
        ("actions.turn", [0.0], "'actions.turn' must be"),
        ("actions.speed_change", [5] * 5, "'actions.speed_change' must be"),
        ("actions.dt_s", float("inf"), "'actions.dt_s' must be a number > 0"),
        ("actions.initial_speed_level", 9, "'actions.initial_speed_level' must be a level"),
        ("lidar.angles_rad", [0.0], "'lidar.angles_rad' must be"),
        ("lidar.max_range_m", float("nan"), "'lidar.max_range_m' must be a finite range"),
        ("pair.cane_length_m", "1.5", "'pair' needs"),
        ("observation.layout", [{"name": "x", "size": 3, "scale": 1.0}], "lacks the parts"),
        ("observation.layout.0.size", 999, "add up to"),
        ("observation.layout.-1", {"name": "pedestrian_0", "size": 3, "scale": 4.0}, "two scales"),
        ("observation.history", 0, "'observation.history' must be a count"),
        ("observation.history", 2, "times a history of 2"),
        ("observation.pedestrian_visibility", {"rule": "xray"}, "needs a rule, scan or all"),
        ("observation.pedestrian_visibility", {"rule": "scan"}, "needs radius_m"),
    ],
)
def test_a_malformed_sidecar_names_its_key(exported, tmp_path, key, value, says):
    """The runtime reads a sidecar as data: each broken key is one SidecarError naming it."""
    from gdrl.deploy.runtime import load_card
    from gdrl.deploy.sidecar import SidecarError

    card = json.loads(Path(f"{exported['vector']}.json").read_text())
    path = tmp_path / "policy.onnx.json"
    path.write_text(json.dumps(_broken(card, key, value)))
    with pytest.raises(SidecarError, match=re.escape(says)) as err:
        load_card(path)
    assert str(err.value).startswith(f"policy sidecar {path}: ") and "\n" not in str(err.value)


def test_a_sidecar_that_is_not_json_or_too_large(tmp_path, monkeypatch):
    import gdrl.deploy.sidecar as sidecar
    from gdrl.deploy.runtime import load_card

    path = tmp_path / "p.onnx.json"
    for text, says in (("{oops", "not JSON"), ("[1, 2]", "not a JSON object")):
        path.write_text(text)
        with pytest.raises(sidecar.SidecarError, match=says):
            load_card(path)
    monkeypatch.setattr(sidecar, "MAX_SIDECAR_BYTES", 4)
    with pytest.raises(sidecar.SidecarError, match="larger than 4 bytes"):
        load_card(path)

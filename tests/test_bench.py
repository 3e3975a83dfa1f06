"""gdrl-bench: frozen suites read as data, scored like gdrl.evaluate, put on one board."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest
import torch

from gdrl.bench import SuiteError, read_suite, suite_from_pool, write_suite
from gdrl.bench.freeze import SUITES_DIR, compose, freeze, recipes

# Each shipped suite's content hash. A change here is a changed benchmark: freeze a new
# version (NAME-v2) instead, and keep the old file.
FROZEN = {
    "random-v1": "sha256:c3c315444aedbf92d5cc69b0d8f291e6e73892c1071029bd3998833becf2d945",
    "corridor-v1": "sha256:deea42d5a98d9f98806788ce272ed032d079b064e2b2845be8c1828b479c56d7",
    "floorplan-v1": "sha256:0181353e0aa34c2932f60c71a01ecbd6246bce47ecf8e51fd723daae353880f0",
    "office-v1": "sha256:5c98185179eb304b8ee5e0c1af0790b4b09c62aedf9fbfcbc0994838c55c9751",
    "circle_crossing-v1": "sha256:43ad16365394d4d6625a0224b9770fb4cd4ff87606edcbe5dcef6f957f2da865",
    "flow-v1": "sha256:0d4cc7104b53cf5d87c74149b81ef42e7c531872dc60eeec13412ea8df05a565",
    "junction-v1": "sha256:d71e58a78da6fec187322255aa32e027db5ecd46448eeff6c35698b876918eee",
    "doorway-v1": "sha256:712731b4a48ff655a4a9d6dd29ecefa31de30e060eda61e3778bdf10d6be7300",
}
# regenerated in the default run; the two the lattice plans (half a minute each) in `make suites-check`
QUICK = ("random-v1", "corridor-v1", "circle_crossing-v1", "flow-v1", "junction-v1", "doorway-v1")


def test_every_shipped_suite_is_frozen_with_its_hash():
    shipped = {p.stem for p in SUITES_DIR.glob("*.npz")}
    assert shipped == set(FROZEN) == set(recipes())
    for name, digest in FROZEN.items():
        suite = read_suite(SUITES_DIR / f"{name}.npz")
        assert suite.name == name and suite.hash == digest
        assert suite.num_episodes == recipes()[name]["episodes"]
    standard = compose(["suite=standard"], config_name="bench").suite.suites
    assert list(standard) == list(FROZEN)


@pytest.mark.parametrize(
    "name",
    [n if n in QUICK else pytest.param(n, marks=pytest.mark.slow) for n in FROZEN],
)
def test_the_generators_still_give_each_frozen_suite(name):
    """A generator change that alters a frozen suite fails here: freeze a new version. The maps,
    counts and settings must be equal, the coordinates within 0.1 mm (the last bits of a float
    may round otherwise on another CPU; the file's own hash is exact)."""
    frozen, drawn = read_suite(SUITES_DIR / f"{name}.npz"), freeze(name, recipes()[name])
    for key in ("world", "reward", "episodes", "map_shape", "grid"):
        assert drawn.meta[key] == frozen.meta[key], key
    for key, array in frozen.arrays.items():
        if array.dtype.kind == "f":
            np.testing.assert_allclose(drawn.arrays[key], array, atol=1e-4, err_msg=key)
        else:
            assert np.array_equal(drawn.arrays[key], array), key


@pytest.fixture(scope="module")
def tiny_suite(tmp_path_factory):
    """Eight random-map episodes, frozen from the held-out set gdrl.evaluate draws."""
    recipe = {"overrides": [], "episodes": 8, "scenario_seed": 100000, "seed": 0}
    return write_suite(freeze("tiny-v1", recipe), tmp_path_factory.mktemp("s") / "tiny-v1.npz")


@pytest.fixture(scope="module")
def doors_suite(tmp_path_factory):
    """Eight junction episodes with their people (env/crowd=junction)."""
    overrides = ["env/crowd=junction", "reward.terminate_on_pedestrian_collision=true"]
    recipe = {"overrides": overrides, "episodes": 8, "scenario_seed": 100000, "seed": 0}
    return write_suite(freeze("cross-v1", recipe), tmp_path_factory.mktemp("s") / "cross-v1.npz")


def test_a_suite_keeps_every_part_of_its_pool(tiny_suite):
    from gdrl.envs.factory import guide_dog_env, make_episode_set_env

    cfg = compose(["env.lidar.compile=false"])
    drawn = guide_dog_env(
        make_episode_set_env(cfg, episodes=8, scenario_seed=100000, seed=0, device="cpu")
    ).pool
    pool = read_suite(tiny_suite).pool()
    assert torch.equal(pool.grids.occupied, drawn.grids.occupied)
    assert torch.equal(pool.grids.distance, drawn.grids.distance)
    for name in ("map_index", "start", "goal", "targets", "num_targets", "path_length"):
        assert torch.equal(getattr(pool, name), getattr(drawn, name)), name
    assert torch.equal(pool.difficulty, drawn.difficulty) and pool.scenario == drawn.scenario
    assert all(np.allclose(a, b, atol=1e-6) for a, b in zip(pool.paths, drawn.paths, strict=True))


def test_a_baseline_on_a_suite_scores_what_evaluate_scores(tmp_path, doors_suite):
    """Known answer: the suite's episodes are the held-out set's and its people are drawn at
    its seed, so the pursuit's per-episode results are gdrl.evaluate's on the same 8 junction
    episodes among the same people, one for one."""
    from gdrl.bench.run import policy_contender, run_bench
    from gdrl.evaluate import evaluate_policy

    suite = read_suite(doors_suite)
    record = run_bench(policy_contender(compose(["policy=pursuit"])), [suite], tmp_path / "b")
    overrides = ["env/crowd=junction", "reward.terminate_on_pedestrian_collision=true"]
    evaluate_policy(compose(["policy=pursuit", *overrides]), tmp_path / "e", episodes=8)
    expected = json.loads((tmp_path / "e" / "eval.json").read_text())["episodes"]
    rows = record["suites"]["cross-v1"]["rows"]
    keys = ("outcome", "steps", "pedestrian_collision", "min_pedestrian_distance_m", "spl")
    assert [[r[k] for k in keys] for r in rows] == [[r[k] for k in keys] for r in expected]
    assert any(r["pedestrian_collision"] for r in rows)  # the episode-end rule is the suite's
    written = json.loads((tmp_path / "b" / "bench.json").read_text())
    assert written["suites"]["cross-v1"]["hash"] == suite.hash
    assert written["agent"] == {"name": "pursuit", "kind": "baseline", "policy": "pursuit"}
    assert "| pursuit |" in (tmp_path / "b" / "bench.md").read_text()


def _rewrite(source, target, **changes):
    """``source``'s members with ``changes`` (None drops one), saved to ``target``."""
    with np.load(source, allow_pickle=False) as npz:
        members = {name: npz[name] for name in npz.files}
    for name, value in changes.items():
        if value is None:
            members.pop(name)
        else:
            members[name] = value
    np.savez_compressed(target, **members)
    return target


def _meta(source, **keys):
    with np.load(source, allow_pickle=False) as npz:
        meta = json.loads(str(npz["meta"]))
    meta.update(keys)
    return np.array(json.dumps(meta))


def _digits(source, grid):
    """``source``'s meta with a 5000-digit origin (JSON allows it; Python refuses to read it)."""
    text = str(_meta(source, grid={**grid, "origin": [12345.5, 0.0]}))
    return np.array(text.replace("12345.5", "9" * 5000))


def test_each_malformed_suite_file_has_its_line(tmp_path, tiny_suite):
    """Read as data: each way a file can be wrong is one SuiteError naming the file and what."""
    with np.load(tiny_suite, allow_pickle=False) as npz:
        map_index, start, meta = npz["map_index"], npz["start"], json.loads(str(npz["meta"]))
    world, grid = meta["world"], meta["grid"]
    nudged = start.copy()
    nudged[0, 0] += 0.01
    cases = {
        "altered": ({"start": nudged}, "does not match its hash"),
        "missing": ({"goal": None}, r"missing \['goal'\]"),
        "extra": ({"payload": np.zeros(3)}, r"unknown \['payload'\]"),
        "dtype": ({"start": start.astype(np.int64)}, "'start' is int64"),
        "float64": ({"start": start.astype(np.float64)}, "'start' is float64 of 2 dims, not <f4"),
        "float16": ({"start": start.astype(np.float16)}, "'start' is float16"),
        "length": ({"path_length": np.zeros(8, np.float32)}, "'path_length' holds lengths"),
        "keys": ({"meta": _meta(tiny_suite, world={**world, "dt": 9.0})}, "a suite sets the world"),
        "ends": (
            {"meta": _meta(tiny_suite, reward={"terminate_on_jackknife": 1})},
            "true or false",
        ),
        "huge": ({"meta": _meta(tiny_suite, grid={**grid, "origin": [10**400, 0]})}, "grid origin"),
        "digits": ({"meta": _digits(tiny_suite, grid)}, "'meta' is not JSON"),
        "index": ({"map_index": map_index + 99}, r"'map_index' holds values outside \[0, 7\]"),
        "rows": ({"goal": np.zeros((3, 2), np.float32)}, "are not its 8 episodes"),
        "meta": ({"meta": np.array("{not json")}, "'meta' is not JSON"),
        "name": ({"meta": _meta(tiny_suite, name="../../etc")}, "is not NAME-vN"),
        "format": ({"meta": _meta(tiny_suite, format="other/9")}, "format 'other/9'"),
        "world": ({"meta": _meta(tiny_suite, world={"scenario": "random"})}, "world 'resolution'"),
        "pickled": ({"goal": np.array([object()] * 8)}, r"goal.npy holds objects \(pickles\)"),
    }
    for case, (changes, reason) in cases.items():
        path = _rewrite(tiny_suite, tmp_path / f"{case}.npz", **changes)
        with pytest.raises(SuiteError, match=reason) as err:
            read_suite(path)
        assert str(err.value).startswith(f"suite {path}: ") and "\n" not in str(err.value), case
        assert str(err.value).count(str(path)) == 1, err.value  # said once, not wrapped


def test_a_suite_file_is_sized_before_it_is_inflated(tmp_path, tiny_suite, monkeypatch):
    import gdrl.bench.checks as checks

    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(SuiteError, match="not a suite file"):
        read_suite(tmp_path / "junk.npz")
    with pytest.raises(SuiteError, match="no such file"):
        read_suite(tmp_path / "absent.npz")
    bomb = tmp_path / "bomb.npz"  # the suite, its goals 1 MiB of zeros when inflated
    with zipfile.ZipFile(tiny_suite) as src, zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
        for info in src.infolist():
            z.writestr(
                info.filename, src.read(info) if info.filename != "goal.npy" else b"\0" * (1 << 20)
            )
    monkeypatch.setattr(checks, "MAX_MEMBER_BYTES", 1 << 16)
    with pytest.raises(SuiteError, match="goal.npy inflates to 1048576 bytes, over the limit"):
        read_suite(bomb)
    liar = tmp_path / "liar.npz"  # goal.npy declares 2**42 floats and holds 16 bytes
    header = {"descr": "<f4", "fortran_order": False, "shape": (2**40, 2)}
    with zipfile.ZipFile(tiny_suite) as src, zipfile.ZipFile(liar, "w") as z:
        for info in src.infolist():
            if info.filename != "goal.npy":
                z.writestr(info.filename, src.read(info))
        with z.open("goal.npy", "w") as member:
            np.lib.format.write_array_header_1_0(member, header)
            member.write(b"\0" * 16)
    with pytest.raises(SuiteError, match=r"goal.npy declares 8796093022208 bytes but holds \d+$"):
        read_suite(liar)
    monkeypatch.setattr(checks, "MAX_FILE_BYTES", 100)
    with pytest.raises(SuiteError, match="more than a suite's 100"):
        read_suite(tiny_suite)


def test_a_pool_round_trips_through_a_suite_file(tmp_path):
    """A pool with people's walkways and several maps: every array comes back as it went in."""
    from gdrl.envs.guide_dog import GuideDogEnv

    env = GuideDogEnv(batch_size=[2], scenario="doorway", pool_size=5, lidar={"compile": False})
    meta = {"name": "cross-v1", "description": "", "recipe": {}, "reward": {}}
    meta["world"] = {"scenario": "doorway", "resolution": 0.2, "safety_margin": 0.3}
    meta["world"]["max_steps"] = 300
    path = write_suite(suite_from_pool(env.pool, meta), tmp_path / "cross-v1.npz")
    pool = read_suite(path).pool()
    for name in ("map_index", "start", "goal", "targets", "walkways", "num_walkways"):
        assert torch.equal(getattr(pool, name), getattr(env.pool, name)), name
    assert pool.walkways.shape[1] > 0 and torch.equal(pool.grids.occupied, env.pool.grids.occupied)


def _record(name, kind, suites, seed=None):
    """A bench.json record of hand-made episodes: ``suites`` maps a suite to
    (hash, [safe success of each episode])."""
    from gdrl.bench.run import BENCH_FORMAT

    def row(safe):
        flags = {"robot_collision": not safe, "follower_collision": False, "jackknife": False}
        return {"success": safe, "spl": float(safe), "time_to_goal_s": 10.0, **flags}

    def result(digest, outcomes):
        rate = sum(outcomes) / len(outcomes)
        summary = {"safe_success_rate": rate, "spl": rate, "robot_collision_rate": 1 - rate}
        summary.update(follower_collision_rate=0.0, mean_time_to_goal_s=10.0)
        return {
            "hash": digest,
            "episodes": len(outcomes),
            "summary": summary,
            "rows": [row(s) for s in outcomes],
        }

    return {
        "format": BENCH_FORMAT,
        "gdrl_version": "0.1.0",
        "set": "test",
        "agent": {"name": name, "kind": kind, "seed": seed},
        "suites": {s: result(*v) for s, v in suites.items()},
    }


def test_the_board_is_over_seeds_for_agents_and_over_episodes_for_one_run(tmp_path):
    from gdrl.bench.board import BoardError, board
    from gdrl.report import bootstrap_ci

    outcomes = [True] * 6 + [False] * 2
    runs = [
        (tmp_path / "a", _record("D3QN", "agent", {"s-v1": ("h1", outcomes)}, seed=0)),
        (tmp_path / "b", _record("D3QN", "agent", {"s-v1": ("h1", [True] * 8)}, seed=1)),
        (tmp_path / "c", _record("lattice", "baseline", {"s-v1": ("h1", outcomes)})),
    ]
    text = board(runs)
    mean, low, high = bootstrap_ci([0.75, 1.0])  # the agent: its two seeds' rates
    assert f"| D3QN | 2 seeds | {mean:.3f} [{low:.3f}, {high:.3f}] |" in text
    mean, low, high = bootstrap_ci([1.0] * 6 + [0.0] * 2)  # the baseline: its 8 episodes
    assert f"| lattice | 1 run | {mean:.3f} [{low:.3f}, {high:.3f}] |" in text
    assert "| lattice | 8 episodes | 0.750 [" in text and text.index("D3QN") < text.index("lattice")
    runs.append((tmp_path / "d", _record("pursuit", "baseline", {"s-v1": ("h2", outcomes)})))
    with pytest.raises(BoardError, match="suite s-v1 was scored on different contents"):
        board(runs)


def _cli(module, *args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", module, *map(str, args)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=cwd,
    )


def test_the_bench_and_board_commands(tmp_path, tiny_suite):
    """``python -m gdrl.bench`` on a suite file, then ``gdrl.bench.board``; bad input is one
    line and exit code 2."""
    out = tmp_path / "pursuit"
    run = _cli(
        "gdrl.bench",
        "policy=pursuit",
        f"suite.suites=[{tiny_suite}]",
        "plot_episodes=1",
        f"hydra.run.dir={out}",
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert "| pursuit |" in run.stdout and (out / "tiny-v1" / "trajectories.png").is_file()
    board = _cli("gdrl.bench.board", out, "--out", tmp_path / "board.md")
    assert board.returncode == 0, board.stderr
    assert "## tiny-v1" in (tmp_path / "board.md").read_text()
    bad = _rewrite(tiny_suite, tmp_path / "bad-v1.npz", goal=None)
    run = _cli("gdrl.bench", "policy=pursuit", f"suite.suites=[{bad}]", f"hydra.run.dir={out}")
    assert run.returncode == 2 and run.stderr.startswith(f"error: suite {bad}: "), run.stderr
    assert len(run.stderr.strip().splitlines()) == 1, run.stderr


def test_a_suite_that_is_not_there_and_an_empty_board(tmp_path, capsys):
    from gdrl.bench.board import main
    from gdrl.bench.run import resolve_suites

    with pytest.raises(SuiteError, match=r"suite nowhere-v1: neither a shipped suite \(\["):
        resolve_suites(["nowhere-v1"])
    assert main([str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("error: no bench.json under")


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    from gdrl.train import train
    from tests.conftest import TINY, composed

    out = tmp_path_factory.mktemp("run")
    train(composed(*TINY), out)
    return out / "checkpoint.pt"


def test_an_agent_on_a_suite_scores_what_evaluate_scores(
    tmp_path, tiny_suite, doors_suite, checkpoint
):
    """A checkpoint runs in its own env under the suite's world: its per-episode results are
    gdrl.evaluate's on the same held-out episodes and time limit; an agent trained without
    people meets the suite's people."""
    from gdrl.bench.run import checkpoint_contender, run_bench
    from gdrl.evaluate import evaluate_checkpoint

    contender = checkpoint_contender(checkpoint, variant="tiny agent")
    record = run_bench(contender, [read_suite(tiny_suite)], tmp_path / "b")
    evaluate_checkpoint(checkpoint, tmp_path / "e", episodes=8, max_steps=300, plot_episodes=0)
    expected = json.loads((tmp_path / "e" / "eval.json").read_text())["episodes"]
    keys = ("outcome", "steps", "episode_return", "min_follower_clearance_m")
    rows = record["suites"]["tiny-v1"]["rows"]
    assert [[r[k] for k in keys] for r in rows] == [[r[k] for k in keys] for r in expected]
    assert record["agent"]["name"] == "tiny agent" and record["agent"]["kind"] == "agent"
    among = run_bench(contender, [read_suite(doors_suite)], tmp_path / "d")["suites"]["cross-v1"]
    assert all(r["pedestrian_collision"] is not None for r in among["rows"])


def test_an_agent_benched_under_a_shield_is_named_for_it(tmp_path, tiny_suite, checkpoint):
    """``shield=NAME`` filters a checkpoint's actions on a suite and joins its name; a baseline
    under a shield is refused in one line."""
    from functools import partial

    from gdrl.bench.run import checkpoint_contender, run_bench
    from gdrl.shield import Shield

    build = partial(Shield.for_policy, knows="map", horizon=4, primitives=1)
    contender = checkpoint_contender(checkpoint, shield=build, shield_name="map")
    assert contender.name.endswith(" + map shield") and contender.facts["shield"] == "map"
    summary = run_bench(contender, [read_suite(tiny_suite)], tmp_path / "b")["suites"]["tiny-v1"]
    assert "shield_interventions_per_episode" in summary["summary"]
    assert all(r["shield_interventions"] is not None for r in summary["rows"])
    plain = checkpoint_contender(checkpoint)
    assert " + " not in plain.name and plain.facts["shield"] is None
    run = _cli("gdrl.bench", "policy=pursuit", "shield=map", f"hydra.run.dir={tmp_path / 'p'}")
    assert run.returncode == 2 and "shield=NAME filters a trained agent's actions" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1, run.stderr


def test_a_hostile_checkpoint_is_refused_by_the_bench(tmp_path, tiny_suite, checkpoint):
    from gdrl.checkpoint import load_checkpoint

    class Spawns:
        def __reduce__(self):
            import os

            return (os.system, (f"touch {tmp_path / 'ran'}",))

    payload = load_checkpoint(checkpoint, key="checkpoint")
    hostile = tmp_path / "hostile.pt"
    torch.save({**payload, "config": Spawns()}, hostile)
    run = _cli(
        "gdrl.bench",
        f"checkpoint={hostile}",
        f"suite.suites=[{tiny_suite}]",
        f"hydra.run.dir={tmp_path / 'out'}",
    )
    assert run.returncode == 2 and f"cannot read checkpoint {hostile} as data" in run.stderr
    assert not (tmp_path / "ran").exists()


def test_a_ros_map_suite_keeps_the_maps_resolution_and_origin(tmp_path):
    """A map's own cells (0.05 m, offset origin), not the env's 0.2 m, come back from a suite."""
    from gdrl.envs.guide_dog import GuideDogEnv
    from tests.conftest import write_ros_map

    rows = np.zeros((120, 160), bool)
    rows[[0, -1], :] = rows[:, [0, -1]] = True
    yaml_path = write_ros_map(tmp_path, rows, resolution=0.05, origin=(-2.0, 1.5, 0.0))
    env = GuideDogEnv(
        batch_size=[2],
        scenario="map",
        map_file=yaml_path,
        pool_size=3,
        lidar={"compile": False},
        start=[2.0, 4.0, 0.0],
        goal=[5.0, 5.0],
    )
    meta = {"name": "room-v1", "description": "", "recipe": {}, "reward": {}}
    meta["world"] = {"scenario": "map", "resolution": 0.2, "safety_margin": 0.3, "max_steps": 9}
    grids = (
        read_suite(write_suite(suite_from_pool(env.pool, meta), tmp_path / "r.npz")).pool().grids
    )
    assert grids.resolution == 0.05 and grids.origin == (-2.0, 1.5)
    assert torch.equal(grids.inflated, env.pool.grids.inflated)


def test_a_contender_routed_along_the_lattice_takes_a_suite_routed(tiny_suite):
    """``env.route=lattice`` is the contender's own: the suite's episodes, unchecked, get their
    targets along the lattice's plans (and those without one keep the suite's)."""
    from gdrl.bench.run import suite_env

    suite = read_suite(tiny_suite)
    env = suite_env(compose(["env.lidar.compile=false", "env.route=lattice"]), suite)
    assert env.feasibility is None and env.routes.planned + env.routes.kept == 8
    assert env.routes.planned >= 6  # the held-out random maps the lattice plans (8 of 8 at seed 0)
    frozen = suite.pool()
    assert torch.equal(env.pool.start, frozen.start) and torch.equal(env.pool.goal, frozen.goal)
    assert not torch.equal(env.pool.targets[:, :3], frozen.targets[:, :3])

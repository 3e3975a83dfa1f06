"""gdrl.report on hand-made run directories: known numbers, and broken runs named, not fatal."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from gdrl.report import bootstrap_ci, find_runs, write_report


def make_run(root, name, reward, seed, summary=None, curve=True, extra=None, trajectories=()):
    run = root / name
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "config.yaml").write_text(
        yaml.safe_dump({"reward": {"name": reward}, "seed": seed, **(extra or {})})
    )
    if summary is not None:
        payload = {"summary": summary, "episodes": [], "trajectories": list(trajectories)}
        (run / "eval.json").write_text(json.dumps(payload))
    if curve:
        scalars = run / "train" / "scalars" / "train"
        scalars.mkdir(parents=True)
        frames = np.arange(1, 11) * 1000
        (scalars / "episode_reward.csv").write_text(
            "\n".join(f"{f},{seed + f / 1000}" for f in frames)
        )
        (scalars / "loss.csv").write_text("\n".join(f"{i},{1 / i}" for i in range(1, 11)))
    return run


def test_table_holds_the_runs_numbers(tmp_path):
    follower = {"paper": [0.1, 0.2, 0.0], "robot_only": [0.5, 0.7, 0.6]}
    for variant, rates in follower.items():
        for seed, rate in enumerate(rates):
            make_run(
                tmp_path,
                f"{variant}{seed}",
                variant,
                seed,
                {"success_rate": 0.8, "follower_collision_rate": rate},
            )
    report = write_report(tmp_path).read_text()
    rows = {
        line.split("|")[1].strip(): line for line in report.splitlines() if line.startswith("| ")
    }
    paper_cell, robot_cell = (c.strip() for c in rows["follower_collision_rate"].split("|")[2:4])
    assert paper_cell.startswith(f"{np.mean(follower['paper']):.3f}")
    assert robot_cell.startswith(f"{np.mean(follower['robot_only']):.3f}")
    assert rows["seeds"].split("|")[2].strip() == "3"
    assert (tmp_path / "report_reward.png").is_file() and (tmp_path / "report_loss.png").is_file()
    assert "6 of 6 runs intact" in report


def test_broken_runs_are_named_and_the_rest_reported(tmp_path):
    make_run(tmp_path, "good0", "paper", 0, {"success_rate": 1.0})
    make_run(tmp_path, "good1", "robot_only", 0, {"success_rate": 0.5})
    corrupt = make_run(tmp_path, "corrupt", "paper", 1, None)
    (corrupt / "eval.json").write_text("{not json")
    make_run(tmp_path, "unfinished", "paper", 2, None, curve=False)
    report = write_report(tmp_path).read_text()
    assert "2 of 4 runs intact" in report
    assert "corrupt eval.json" in report and str(corrupt) in report
    assert "no eval.json" in report
    assert "| success_rate | 1.000 | 0.500 |" in report


def test_mixed_variants_and_empty_dirs(tmp_path):
    for i, reward in enumerate(["paper", "robot_only", "mine"]):
        make_run(tmp_path, f"r{i}", reward, 0, {"success_rate": 0.5})
    assert "expected the two variants" in write_report(tmp_path).read_text()
    with pytest.raises(ValueError, match="no runs found"):
        write_report(tmp_path / "r0" / "train")
    with pytest.raises(FileNotFoundError):
        write_report(tmp_path / "nowhere")
    assert len(find_runs(tmp_path)) == 3


def test_bootstrap_ci_known_cases():
    mean, low, high = bootstrap_ci([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    assert mean == pytest.approx(3.5) and 1.0 <= low < 3.5 < high <= 6.0
    assert bootstrap_ci([0.7, 0.7, 0.7]) == (
        pytest.approx(0.7),
        pytest.approx(0.7),
        pytest.approx(0.7),
    )
    single = bootstrap_ci([0.4])
    assert single[0] == 0.4 and np.isnan(single[1])


def test_trajectory_figure_needs_the_same_held_out_episodes(tmp_path):
    path = [
        {"episode": 0, "outcome": "goal", "robot_xy": [[0, 0], [1, 0]], "follower_xy": [[0, 0]]}
    ]
    for reward, scenario_seed in (("paper", 1), ("robot_only", 2)):
        extra = {
            "env": {"scenario": "corridor"},
            "eval": {"episodes": 4, "scenario_seed": scenario_seed},
        }
        make_run(tmp_path, reward, reward, 0, {"success_rate": 1.0}, extra=extra, trajectories=path)
    report = write_report(tmp_path).read_text()
    assert "No trajectory figure: the variants were evaluated on different held-out" in report
    assert not (tmp_path / "report_trajectories.png").exists()


def test_trajectory_figure_needs_paths(tmp_path):
    make_run(tmp_path, "a", "paper", 0, {"success_rate": 1.0})
    make_run(tmp_path, "b", "robot_only", 0, {"success_rate": 1.0})
    assert (
        "No trajectory figure: fewer than two variants kept" in write_report(tmp_path).read_text()
    )


def test_safe_success_is_derived_from_the_episodes_of_older_runs(tmp_path):
    for reward, follower in (("paper", [False, False]), ("robot_only", [True, False])):
        run = make_run(tmp_path, reward, reward, 0, {"success_rate": 1.0})
        episodes = [{"success": True, "follower_collision": f} for f in follower]
        (run / "eval.json").write_text(
            json.dumps({"summary": {"success_rate": 1.0}, "episodes": episodes})
        )
    report = write_report(tmp_path).read_text()
    assert "| safe_success_rate | 1.000 | 0.500 |" in report


def test_learning_curves_come_from_eval_json_with_any_logger(tmp_path):
    """Runs trained with logger=none have no CSV files: the curves in eval.json draw Figs. 7/8."""
    curves = {"frames": [1000, 2000, 3000], "episode_reward": [0.5, 1.0, 1.5], "success": [0, 0, 1]}
    curves.update(updates=[10, 20], loss=[1.0, 0.5])
    for variant in ("paper", "robot_only"):
        for seed in range(2):
            run = make_run(
                tmp_path, f"{variant}{seed}", variant, seed, {"success_rate": 1.0}, curve=False
            )
            payload = json.loads((run / "eval.json").read_text())
            (run / "eval.json").write_text(json.dumps({**payload, "curves": curves}))
    runs = find_runs(tmp_path)
    x, y = runs[0].reward_curve
    assert x.tolist() == [1000, 2000, 3000] and y.tolist() == [0.5, 1.0, 1.5]
    assert runs[0].loss_curve[1].tolist() == [1.0, 0.5]
    write_report(tmp_path)
    assert (tmp_path / "report_reward.png").is_file() and (tmp_path / "report_loss.png").is_file()


def test_agents_against_baselines_per_scenario(tmp_path):
    """A baseline evaluated once gets its CI over episodes, agents over seeds; one table per
    scenario, named by the summary's scenario."""
    episodes = [
        {"success": i < 3, "follower_collision": i == 3, "robot_collision": False, "spl": 0.9}
        for i in range(4)
    ]
    base = make_run(tmp_path, "lattice", "paper", 0, None, curve=False)
    summary = {"policy": "lattice", "scenario": "corridor", "decision_ms_per_step": 12.0}
    (base / "eval.json").write_text(json.dumps({"summary": summary, "episodes": episodes}))
    for seed, rate in enumerate([0.5, 0.7]):
        agent = {"variant": "D3QN paper (corridor-trained)", "scenario": "corridor"}
        make_run(tmp_path, f"a{seed}", "paper", 0, {**agent, "safe_success_rate": rate}, False)
    make_run(tmp_path, "r", "paper", 0, {**agent, "scenario": "random", "spl": 0.5}, False)
    report = write_report(tmp_path).read_text()
    assert "## Agents against baselines" in report and "### corridor" in report
    assert "### random" in report
    corridor = report.split("### corridor")[1].split("###")[0]
    lattice = next(line for line in corridor.splitlines() if line.startswith("| lattice"))
    cells = [c.strip() for c in lattice.split("|")]
    assert cells[2] == "4 episodes" and cells[3].startswith("0.750 [")  # 3 of 4 safe
    assert cells[-2] == "12.0"
    agent_row = next(line for line in corridor.splitlines() if line.startswith("| D3QN"))
    cells = [c.strip() for c in agent_row.split("|")]
    assert cells[2] == "2 seeds" and cells[3].startswith("0.600 [")
    assert "expected the two variants" not in report


def test_with_pedestrians_the_comparison_adds_their_collisions(tmp_path):
    episodes = [
        {
            "success": True,
            "follower_collision": False,
            "robot_collision": False,
            "pedestrian_collision": i == 0,
        }
        for i in range(4)
    ]
    base = make_run(tmp_path, "pursuit", "paper", 0, None, curve=False)
    summary = {"policy": "pursuit", "scenario": "random", "pedestrian_collision_rate": 0.25}
    (base / "eval.json").write_text(json.dumps({"summary": summary, "episodes": episodes}))
    agent = {"variant": "D3QN paper (random-trained)", "scenario": "random"}
    for seed, rate in enumerate([0.5, 0.7]):
        make_run(
            tmp_path, f"a{seed}", "paper", 0, {**agent, "pedestrian_collision_rate": rate}, False
        )
    report = write_report(tmp_path).read_text()
    table = report.split("### random")[1]
    assert "pedestrian coll." in table.splitlines()[2]
    pursuit = next(line for line in table.splitlines() if line.startswith("| pursuit"))
    assert [c.strip() for c in pursuit.split("|")][-3].startswith("0.250 [")
    agent_row = next(line for line in table.splitlines() if line.startswith("| D3QN"))
    assert [c.strip() for c in agent_row.split("|")][-3].startswith("0.600 [")


def test_how_a_run_chose_its_snapshot_does_not_change_its_held_out_set(tmp_path):
    from gdrl.report import _held_out_setup

    held_out = {"episodes": 4, "scenario_seed": 1, "max_steps": 40}
    evals = {
        "a": {**held_out, "select": "last"},
        "b": {**held_out, "select": "best", "validation_episodes": 256},
        "c": {**held_out, "scenario_seed": 2},
    }
    for name, ev in evals.items():
        extra = {"env": {"scenario": "corridor"}, "eval": ev}
        make_run(tmp_path, name, "paper", 0, {"success_rate": 1.0}, extra=extra)
    setups = {run.path.name: _held_out_setup(run) for run in find_runs(tmp_path)}
    assert setups["a"] == setups["b"] != setups["c"]

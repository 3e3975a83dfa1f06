"""The robustness grid: a contender on frozen suites under follower models and fault levels."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from gdrl.bench import read_suite
from gdrl.bench.freeze import SUITES_DIR, compose
from gdrl.bench.robustness import grid_table, plot_grid, run_grid
from gdrl.bench.run import policy_contender, run_bench


@pytest.fixture(scope="module")
def pursuit():
    return policy_contender(compose(["policy=pursuit"]))


def test_the_nominal_cell_is_the_bench_and_each_cell_its_own_world(pursuit, tmp_path):
    """Known answer: (rigid, none) is the suite as gdrl.bench scores it. The pursuit steers by
    the targets alone, so a LiDAR that returns nothing changes none of its episodes; a person on
    a leash changes some."""
    suite = read_suite(SUITES_DIR / "random-v1.npz")
    levels = {"none": {}, "blind": {"lidar_dropout": [1.0, 1.0]}}
    grid = run_grid(pursuit, [suite], ["rigid", "leash"], levels)
    bench = run_bench(pursuit, [suite], tmp_path / "b")["suites"]["random-v1"]["summary"]
    cells = grid["random-v1"]
    assert cells["rigid"]["none"]["safe_success"][0] == bench["safe_success_rate"]
    assert cells["rigid"]["none"]["summary"]["success_rate"] == bench["success_rate"]
    low, high = cells["rigid"]["none"]["safe_success"][1:]
    assert low <= bench["safe_success_rate"] <= high
    assert cells["rigid"]["blind"]["safe_success"][0] == bench["safe_success_rate"]
    assert cells["leash"]["none"]["safe_success"][0] != bench["safe_success_rate"]
    table = grid_table(grid)
    assert "| leash |" in table and "| follower | none | blind |" in table
    plot_grid(grid, tmp_path / "grid.png", "pursuit")
    assert (tmp_path / "grid.png").stat().st_size > 0


def test_a_cell_runs_its_own_faults_and_the_bench_the_nominal_world(pursuit, tmp_path):
    """A contender whose env has faults and a person on a leash (as an agent trained with
    ``experiment=randomised`` has) is benched in the nominal world, and the grid's ``none``
    level has no faults: both score what the plain pursuit scores."""
    faulty = policy_contender(
        compose(["policy=pursuit", "env.follower.model=leash", "env.perturbations.latency=[2,2]"])
    )
    suite = read_suite(SUITES_DIR / "random-v1.npz")
    plain = run_bench(pursuit, [suite], tmp_path / "a")["suites"]["random-v1"]
    benched = run_bench(faulty, [suite], tmp_path / "b")["suites"]["random-v1"]
    assert benched["rows"] == plain["rows"]
    grid = run_grid(faulty, [suite], ["rigid"], {"none": {}, "late": {"latency": [2, 2]}})
    cells = grid["random-v1"]["rigid"]
    assert cells["none"]["safe_success"][0] == plain["summary"]["safe_success_rate"]
    assert cells["late"]["safe_success"][0] != cells["none"]["safe_success"][0]


def test_crowd_suites_and_empty_grids_are_refused_up_front():
    from gdrl.bench.robustness import check_grid

    with pytest.raises(ValueError, match="people"):
        check_grid(["rigid", "leash"], {"none": {}}, [read_suite(SUITES_DIR / "flow-v1.npz")])
    with pytest.raises(ValueError, match="levels"):
        check_grid(["rigid"], {})
    with pytest.raises(ValueError, match="followers"):
        check_grid(["trailer"], {"none": {}})


def _robustness(*overrides, cwd):
    command = [sys.executable, "-m", "gdrl.bench.robustness", *overrides, f"hydra.run.dir={cwd}"]
    return subprocess.run(command, capture_output=True, text=True, cwd=cwd)


def test_robustness_cli_writes_the_grid_and_refuses_bad_levels_in_one_line(tmp_path):
    run = _robustness(
        "policy=pursuit", "followers=[walker]", "~levels.mild", "~levels.strong", cwd=tmp_path
    )
    assert run.returncode == 0, run.stderr[-2000:]
    record = json.loads((tmp_path / "robustness.json").read_text())
    assert list(record["grid"]["random-v1"]) == ["walker"]
    assert (tmp_path / "robustness.png").is_file()
    assert "policy=pursuit" in record["command"]
    bad = _robustness("policy=pursuit", "+levels.mild.wheel=[1,2]", cwd=tmp_path)
    assert bad.returncode == 2
    assert "robustness.levels.mild: unknown key(s) ['wheel']" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


def _record(name, values, command="python -m gdrl.bench.robustness ..."):
    grid = {"random-v1": {"rigid": {"none": {"safe_success": [values[0], 0, 1]},
                                    "strong": {"safe_success": [values[1], 0, 1]}}}}  # fmt: skip
    return {"agent": {"name": name}, "command": command, "grid": grid}


def test_the_robustness_board_averages_a_contenders_runs(tmp_path):
    """Known answer: two seeds at 0.8 and 0.9 give a cell of 0.85; another contender keeps its
    own table; runs of one contender with different grids are refused, naming the cell."""
    from gdrl.bench.robustness_board import main, merged_grids

    records = [
        _record("agent", (0.8, 0.5)),
        _record("agent", (0.9, 0.7)),
        _record("lattice", (1, 1)),
    ]
    merged = merged_grids(records)
    cell = merged["agent"]["random-v1"]["rigid"]
    assert cell["none"]["safe_success"][0] == pytest.approx(0.85)
    assert cell["strong"]["safe_success"][0] == pytest.approx(0.6) and cell["strong"]["runs"] == 2
    assert merged["lattice"]["random-v1"]["rigid"]["none"]["safe_success"] == [1, 0, 1]
    for i, record in enumerate(records):
        (tmp_path / str(i)).mkdir()
        (tmp_path / str(i) / "robustness.json").write_text(json.dumps(record))
    main([str(tmp_path), "--out", str(tmp_path / "board.md")])
    text = (tmp_path / "board.md").read_text()
    assert "## agent (2 runs)" in text and "| rigid | 0.850 [" in text
    assert (tmp_path / "board_agent.png").is_file()
    odd = _record("agent", (0.8, 0.5))
    odd["grid"]["random-v1"]["rigid"].pop("strong")
    with pytest.raises(ValueError, match="different grids"):
        merged_grids([odd, _record("agent", (0.9, 0.7))][::-1])

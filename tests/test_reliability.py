"""Reliability: a user's mistake is one line and exit code 2, SIGTERM leaves a checkpoint to
resume, a stale temporary file goes, a finished run is not trained again."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gdrl.checkpoint import load_checkpoint
from gdrl.train import train
from tests.conftest import TINY, composed

ROOT = Path(__file__).resolve().parents[1]


def _run(*args, env=None, **kwargs):
    return subprocess.run(
        [sys.executable, "-m", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        timeout=300,
        **kwargs,
    )


@pytest.mark.parametrize(
    "app, override, key",
    [
        ("gdrl.train", "algo.lr=-1", "algo.lr"),
        ("gdrl.train", "env.batch_size=[0]", "env.batch_size"),
        ("gdrl.train", "env.scenario=forest", "env.scenario"),
        ("gdrl.train", "algo.lrr=1", "algo.lrr"),  # Hydra's composition errors, made one line
        ("gdrl.train", "env.lidar.beams=abc", "env.lidar.beams"),
        ("gdrl.evaluate", "policy=teleport", "policy/teleport"),
        ("gdrl.evaluate", "checkpoint=/nowhere/checkpoint.pt", "/nowhere/checkpoint.pt"),
        ("gdrl.export", "checkpoint=/nowhere/checkpoint.pt", "/nowhere/checkpoint.pt"),
    ],
)
def test_a_bad_input_is_one_line_and_exit_code_2(tmp_path, app, override, key):
    done = _run(app, override, f"hydra.run.dir={tmp_path}")
    assert done.returncode == 2, done.stderr[-2000:]
    lines = [line for line in done.stderr.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1 and key in lines[0], done.stderr[-2000:]
    assert "Traceback" not in done.stderr


def test_the_traceback_stays_with_hydra_full_error(tmp_path):
    done = _run(
        "gdrl.train", "algo.lr=-1", f"hydra.run.dir={tmp_path}", env={"HYDRA_FULL_ERROR": "1"}
    )
    assert done.returncode == 1 and "Traceback" in done.stderr


def test_sigterm_writes_a_checkpoint_that_resumes(tmp_path):
    run = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "gdrl.train",
        *TINY,
        "algo.total_frames=1000000",
        "checkpoint.every_frames=0",
        f"hydra.run.dir={run}",
    ]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    first_batch = run / "train" / "scalars" / "train" / "epsilon.csv"
    deadline = time.monotonic() + 240
    while not first_batch.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 128 + signal.SIGTERM, err[-2000:]
    assert "continue with resume=" in err
    saved = load_checkpoint(run / "checkpoint.pt")
    frames = saved["state"]["frames"]
    assert 0 < frames < 1_000_000 and not list(run.glob("*.tmp"))
    cfg = composed(*TINY, f"algo.total_frames={frames + 512}", f"resume={run / 'checkpoint.pt'}")
    summary = train(cfg, tmp_path / "resumed")
    assert summary["frames"] == frames + 512


def test_a_stale_temporary_file_is_removed_and_a_finished_run_is_not_trained_again(tmp_path):
    (tmp_path / "checkpoint.pt.tmp").write_bytes(b"half a checkpoint")
    summary = train(composed(*TINY), tmp_path)
    assert not (tmp_path / "checkpoint.pt.tmp").exists()
    before = (tmp_path / "eval.json").stat().st_mtime_ns
    again = train(composed(*TINY, f"resume={tmp_path / 'checkpoint.pt'}"), tmp_path / "again")
    assert again == json.loads((tmp_path / "eval.json").read_text())["summary"]
    assert again["frames"] == summary["frames"]
    assert (tmp_path / "eval.json").stat().st_mtime_ns == before
    assert not (tmp_path / "again" / "checkpoint.pt").exists()


def test_a_failing_job_keeps_the_other_results_and_the_multirun_fails(tmp_path):
    sweep = tmp_path / "sweep"
    done = _run("gdrl.train", "-m", *TINY, "algo.lr=-1,0.001", f"hydra.sweep.dir={sweep}")
    assert done.returncode != 0
    assert "algo.lr must be > 0" in done.stderr
    assert (sweep / "1" / "eval.json").is_file() and not (sweep / "0" / "eval.json").exists()
    from gdrl.report import write_report

    report = write_report(sweep).read_text()
    assert "1 of 2 runs intact" in report
    left_out = report.split("## Runs left out")[1].strip().splitlines()
    assert left_out == [f"- `{sweep / '0'}`: no eval.json (the run failed or has not finished)"]


def _scalar_steps(run: Path) -> dict[str, list[int]]:
    return {
        str(path.relative_to(run)): [
            int(float(row.split(",")[0])) for row in path.read_text().splitlines()
        ]
        for path in run.glob("*/scalars/**/*.csv")
    }


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume_to_the_end(tmp_path):
    """Killed three times at random moments, resumed each time from the last checkpoint: the
    run ends with all its frames, its counters continue, and no curve or CSV holds a step
    twice."""
    import random

    run, total = tmp_path / "run", 12_288
    args = [*TINY, f"algo.total_frames={total}", "checkpoint.every_frames=1024",
            "eval.every_frames=0", f"hydra.run.dir={run}"]  # fmt: skip
    rng = random.Random(0)
    kills = 0
    for _ in range(3):
        resume = [f"resume={run / 'checkpoint.pt'}"] if (run / "checkpoint.pt").exists() else []
        proc = subprocess.Popen(
            [sys.executable, "-m", "gdrl.train", *args, *resume],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        first = run / "train" / "scalars" / "train" / "epsilon.csv"
        deadline = time.monotonic() + 240
        while not first.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        time.sleep(rng.uniform(0.5, 4.0))  # some moment of the run: training, saving, logging
        if proc.poll() is None:
            proc.kill()
            kills += 1
        proc.wait(timeout=60)
        assert load_checkpoint(run / "checkpoint.pt")["state"]["frames"] > 0
    assert kills >= 2
    done = _run("gdrl.train", *args, f"resume={run / 'checkpoint.pt'}")
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads((run / "eval.json").read_text())
    assert result["summary"]["frames"] == total
    curves = result["curves"]
    assert curves["frames"] == sorted(set(curves["frames"]))  # nothing twice, in order
    for name, steps in _scalar_steps(run).items():
        assert steps == sorted(steps) and len(steps) == len(set(steps)), name


@pytest.mark.slow
@pytest.mark.parametrize("compile", [False, True])
def test_the_same_seed_gives_the_same_run(tmp_path, compile):
    """On one machine the same seed gives the same eval.json (timings aside) and loss curve,
    with the loss compiled and without."""
    timings = ("train_seconds", "time_s", "time_share")

    def run(where):
        train(composed(*TINY, "seed=5", f"compile={str(compile).lower()}"), tmp_path / where)
        result = json.loads((tmp_path / where / "eval.json").read_text())
        for key in timings:
            result["summary"].pop(key)
        return result

    first, second = run("a"), run("b")
    assert first["curves"]["loss"] and first == second

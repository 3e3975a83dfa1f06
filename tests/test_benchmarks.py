"""The benchmark scripts refuse nonsense settings with a message, and skip missing peers."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.mark.parametrize(
    "script, args, message",
    [
        ("env_throughput.py", ["--batch-sizes", "0"], "--batch-sizes must all be >= 1"),
        ("env_throughput.py", ["--beams", "0"], "--beams must be >= 1"),
        ("env_throughput.py", ["--pedestrians", "-1"], "--pedestrians must all be >= 0"),
        ("env_throughput.py", ["--models", "vicsek"], "invalid choice: 'vicsek'"),
        ("crowd_models.py", ["--worlds", "0"], "--worlds and --steps must be >= 1"),
        ("vs_highway.py", ["--batch-vector", "-3"], "--batch-vector must be >= 1"),
        ("scaling.py", ["--batch", "0"], "--batch must be >= 1"),
        ("vs_sb3.py", ["--frames", "10"], "--frames must be >= 4096"),
        ("train_throughput.py", ["--repeats", "0"], "--repeats must be >= 1"),
        ("learner.py", ["--rounds", "0"], "--rounds and --updates must be >= 1"),
        ("baselines.py", ["--worlds", "0"], "--worlds and --rounds must be >= 1"),
        ("shield.py", ["--rounds", "0"], "--rounds must be >= 1 and --warmup >= 0"),
        ("deploy.py", ["--repeats", "0"], "--rounds and --repeats must be >= 1"),
        ("kinematics.py", ["--batch-sizes", "0"], "--batch-sizes must all be >= 1"),
        ("kinematics.py", ["--calls", "0"], "--calls and --repeats must be >= 1"),
        ("march.py", ["--casts", "0"], "--rounds, --casts and --batch-sizes must be >= 1"),
        ("march.py", ["--compact-every", "0"], "--compact-every must be >= 1"),
        ("floorplans.py", ["--episodes", "0"], "--episodes must be >= 1"),
        ("followers.py", ["--repeats", "0"], "--batch, --steps and --repeats must be >= 1"),
        ("trunk_dtype.py", ["--batch", "0"], "--rounds and --batch must be >= 1"),
    ],
)
def test_nonsense_settings_are_refused(script, args, message):
    result = subprocess.run(
        [sys.executable, str(BENCH / script), *args], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 2 and message in result.stderr


def test_a_missing_peer_is_skipped(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCH))
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import raises ImportError
    import vs_sb3
    from _train import train_config

    row = vs_sb3.run_sb3(train_config("vector", 4096))
    assert "skipped" in row and "not installed" in row["skipped"]


def test_gpu_script_says_so_without_cuda():
    import torch

    if torch.cuda.is_available():
        pytest.skip("a GPU is present: the script would measure")
    result = subprocess.run(
        [sys.executable, str(BENCH / "gpu.py")], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0 and "no CUDA device" in result.stdout


@pytest.mark.parametrize(
    "fast, bf16, timed",
    [(True, "auto", True), (False, "auto", False), (False, "on", True), (True, "off", False)],
)
def test_learner_times_bf16_only_where_the_cpu_has_kernels(monkeypatch, fast, bf16, timed):
    monkeypatch.syspath_prepend(str(BENCH))
    import learner

    monkeypatch.setattr(learner, "bf16_is_fast", lambda device_type: fast)
    names = learner.variant_names("frames", bf16)
    assert any("bf16" in name for name in names) is timed
    assert "eager" in names and "channels_last + fused Adam + compiled loss (the default)" in names
    assert learner.variant_names("vector", bf16) == learner.VARIANTS
    with pytest.raises(ValueError, match="bf16 must be auto, on or off"):
        learner.variant_names("frames", "maybe")

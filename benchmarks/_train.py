"""Running ``gdrl.train.train`` itself for a benchmark: the default config with a few overrides."""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path

from hydra import compose, initialize_config_dir

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def train_config(
    observation: str = "vector",
    frames: int = 102_400,
    *,
    updates: int | None = None,
    buffer: int | None = None,
    overrides: Sequence[str] = (),
):
    """``conf/train.yaml`` for a timed run (``debug=timed``: no logger, no evaluation or
    checkpoint on the way, a 2-episode final evaluation, not timed), the paper's CNN for frames."""
    base = ["debug=timed", f"algo.total_frames={frames}", f"env.observation={observation}"]
    if updates is not None:
        base.append(f"algo.num_updates={updates}")
    if buffer is not None:
        base.append(f"algo.buffer_size={buffer}")
    if observation == "frames":
        base.append("model=d3qn")
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose(config_name="train", overrides=[*base, *overrides])


def run_gdrl(cfg) -> dict:
    """Frames/s of the training loop (setup and the final evaluation excluded) and its shares."""
    from gdrl.train import train

    with tempfile.TemporaryDirectory() as tmp:
        summary = train(cfg, tmp)
    return {
        "trainer": "gdrl",
        "frames": summary["frames"],
        "seconds": summary["train_seconds"],
        "frames_per_s": summary["frames"] / summary["train_seconds"],
        "time_share": summary["time_share"],
        "time_s": summary["time_s"],
    }

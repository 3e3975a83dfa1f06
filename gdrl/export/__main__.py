"""``python -m gdrl.export checkpoint=PATH format=onnx|pt2 output=FILE`` (or ``gdrl-export``)."""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig

from gdrl.cli import one_line_composition_errors, user_errors
from gdrl.export.graph import FORMATS, export_policy

one_line_composition_errors()  # an override Hydra cannot compose: one line, exit 2


@hydra.main(version_base="1.3", config_path="../../conf", config_name="export")
def main(cfg: DictConfig) -> None:
    with user_errors():
        _main(cfg)


def _main(cfg: DictConfig) -> None:
    if cfg.checkpoint is None:
        raise ValueError("export: give checkpoint=PATH (a checkpoint.pt written by gdrl.train)")
    if cfg.format not in FORMATS:
        raise ValueError(f"format: unknown export format {cfg.format!r}; choose one of {FORMATS}")
    output = cfg.output or Path(cfg.checkpoint).with_name(f"policy.{cfg.format}")
    trust = bool(cfg.trust_checkpoint)
    path = export_policy(cfg.checkpoint, output, format=str(cfg.format), trust=trust)
    print(f"wrote {path} and {path}.json")  # the CLI's output


if __name__ == "__main__":
    main()

"""``python -m gdrl.bench (checkpoint=PATH | policy=NAME) suite=standard`` (or ``gdrl-bench``):
a contender on every suite of a set, into ``bench.json`` and ``bench.md`` in the run directory."""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig

from gdrl.bench.run import checkpoint_contender, policy_contender, resolve_suites, run_bench
from gdrl.cli import one_line_composition_errors, user_errors

log = logging.getLogger(__name__)

one_line_composition_errors()  # an override Hydra cannot compose: one line, exit 2


@hydra.main(version_base="1.3", config_path="../../conf", config_name="bench")
def main(cfg: DictConfig) -> float:
    with user_errors():
        return _main(cfg)


def _main(cfg: DictConfig) -> float:
    from gdrl.train import resolve_device, shield_build

    out_dir = Path(hydra.core.hydra_config.HydraConfig.get().runtime.output_dir)
    if (cfg.checkpoint is None) == (cfg.get("policy") is None):
        raise ValueError(
            "bench: give checkpoint=PATH (a trained agent) or policy=NAME (a baseline)"
        )
    suites = resolve_suites([str(s) for s in cfg.suite.suites])
    shield = shield_build(cfg)
    if cfg.checkpoint is None:
        if shield is not None:
            raise ValueError("shield=NAME filters a trained agent's actions: give checkpoint=PATH")
        contender = policy_contender(cfg)
    else:
        contender = checkpoint_contender(
            cfg.checkpoint,
            trust=bool(cfg.trust_checkpoint),
            variant=cfg.get("variant"),
            shield=shield,
            shield_name=None if shield is None else str(cfg.shield.name),
        )
    record = run_bench(
        contender,
        suites,
        out_dir,
        set_name=str(cfg.suite.name),
        device=resolve_device(str(cfg.device)),
        plot_episodes=int(cfg.plot_episodes),
        command=" ".join(["python -m gdrl.bench", *_overrides()]),
    )
    print((out_dir / "bench.md").read_text())  # the CLI's output
    log.info("wrote %s", out_dir / "bench.json")
    rates = [s["summary"]["safe_success_rate"] for s in record["suites"].values()]
    return sum(rates) / len(rates)


def _overrides() -> list[str]:
    """The command line's overrides, but where the run went (the board knows its folders)."""
    task = hydra.core.hydra_config.HydraConfig.get().overrides.task
    return [o for o in task if not o.startswith("hydra.run.dir=")]


if __name__ == "__main__":
    main()

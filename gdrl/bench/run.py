"""Scoring a trained agent or a baseline on every suite of a set.

Each suite's episodes run as one batch (world ``i`` on episode ``i``) in an env built from the
contender's own config (its observation, actions, robot, sensors) with the suite's world on top
(the time limit, the people, the episode-end rules) and the suite's pool as it is. The results
go to ``bench.json`` (per suite: its name, hash, summary and every episode; the gdrl version)
and a one-row ``bench.md``, and each suite's ``eval.json`` and picture to a folder of its own.
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from gdrl.bench.checks import read_suite
from gdrl.bench.freeze import SUITES_DIR
from gdrl.bench.suite import SCORING_RULES, Suite, SuiteError

__all__ = [
    "BENCH_FORMAT",
    "Contender",
    "checkpoint_contender",
    "policy_contender",
    "resolve_suites",
    "run_bench",
    "suite_env",
]

BENCH_FORMAT = "gdrl-bench/1"


@dataclass
class Contender:
    """What a bench run scores: a trained agent (``kind="agent"``) or a baseline."""

    name: str  # its row on the board
    kind: str  # agent | baseline
    cfg: DictConfig  # the config whose env and reward the suites' worlds go on top of
    build: Callable[[Any, Suite], Any]  # (env, suite) -> the policy for that suite's env
    facts: dict[str, Any] = field(default_factory=dict)  # checkpoint, policy, seed, ...


def checkpoint_contender(
    path: str | Path,
    *,
    trust: bool = False,
    variant: str | None = None,
    shield=None,
    shield_name: str | None = None,
) -> Contender:
    """The greedy agent of checkpoint ``path`` (read as data unless ``trust``), its actions
    filtered by ``shield`` (``(policy, env) -> policy``, e.g.
    :meth:`gdrl.shield.Shield.for_policy`) where given. Unless ``variant`` names it, the agent
    gains :func:`gdrl.shield.shield_suffix` for ``shield_name`` (``conf/shield/``'s ``name``,
    its ``knows`` for the shipped ones)."""
    from gdrl.agent import build_agent
    from gdrl.checkpoint import load_checkpoint, load_loss_state
    from gdrl.evaluate import agent_variant, shield_actor
    from gdrl.loading import run_config
    from gdrl.shield import shield_suffix, trained_shield

    payload = load_checkpoint(path, key="checkpoint", trust=trust)
    cfg = run_config(payload, (), path)
    cfg.compile = False  # one batched decision per step: eager is as fast, and starts at once

    def build(env, suite: Suite):
        agent = build_agent(cfg, env, env.device)
        what = f"checkpoint={path} does not fit suite {suite.name}"
        load_loss_state(agent.loss, payload, what=what)
        agent.actor.eval()
        return shield_actor(shield, agent.actor, env, payload["config"], path)[0]

    worn = (shield_name or "unnamed") if shield is not None else None
    shielded = shield_suffix(worn, trained_shield(payload["config"]))
    name = variant or agent_variant(payload["config"]) + shielded
    facts = {"checkpoint": str(path), "seed": payload["config"].get("seed"), "shield": worn}
    facts["trained_by"] = _training_command(Path(path))
    return Contender(name=name, kind="agent", cfg=cfg, build=build, facts=facts)


def _training_command(checkpoint: Path) -> str | None:
    """``python -m gdrl.train OVERRIDES`` from the Hydra record next to a checkpoint, if any."""
    import yaml

    record = checkpoint.parent / ".hydra" / "overrides.yaml"
    try:
        overrides = yaml.safe_load(record.read_text()) if record.is_file() else None
    except (OSError, yaml.YAMLError):
        return None
    if not isinstance(overrides, list) or not all(isinstance(o, str) for o in overrides):
        return None
    kept = [o for o in overrides if not o.startswith("hydra.run.dir=")]
    return " ".join(["python -m gdrl.train", *kept])


def policy_contender(cfg: DictConfig) -> Contender:
    """The baseline ``cfg.policy`` (``conf/policy/*.yaml``) with ``cfg.env``'s own settings."""
    import hydra

    from gdrl.envs.factory import guide_dog_env

    def build(env, suite: Suite):
        return hydra.utils.instantiate(cfg.policy.build)(guide_dog_env(env))

    name = str(cfg.policy.name)
    return Contender(name=name, kind="baseline", cfg=cfg, build=build, facts={"policy": name})


def resolve_suites(names: list[str]) -> list[Suite]:
    """The suites ``names``: a shipped suite's name (``random-v1``) or a suite file's path."""
    suites = []
    for name in names:
        shipped = SUITES_DIR / f"{name}.npz"
        path = shipped if shipped.is_file() else Path(str(name))
        if not path.is_file():
            known = sorted(p.stem for p in SUITES_DIR.glob("*.npz"))
            raise SuiteError(f"suite {name}: neither a shipped suite ({known}) nor a file")
        suites.append(read_suite(path))
    return suites


def suite_env(cfg: DictConfig, suite: Suite, device="cpu", *, follower=None, perturbations=None):
    """One world per episode of ``suite``, the contender's ``cfg.env`` under the suite's world,
    ``cfg.reward`` under its episode-end rules. The person is on the rigid cane and the robot
    has no faults, unless ``follower`` (``env.follower`` keys) and ``perturbations`` say."""
    from gdrl.envs.factory import make_env

    env = OmegaConf.to_container(cfg.env, resolve=True)
    env.update(copy.deepcopy(suite.meta["world"]))
    # the suite's world is the nominal one: the rigid cane, no faults (gdrl.bench.robustness
    # sets its own), whatever the contender trained among
    env["follower"] = {**env.get("follower", {}), "model": "rigid", **(follower or {})}
    env["perturbations"] = dict(perturbations or {})
    n = suite.num_episodes
    env.update(batch_size=[n], pool_size=n, feasibility="none", device=str(device))
    # SCORING_RULES: what every suite scores by, whatever the contender trained with (a suite
    # file records END_RULES only)
    reward = {
        **OmegaConf.to_container(cfg.reward, resolve=True),
        **SCORING_RULES,
        **suite.meta["reward"],
    }
    try:
        return make_env({"env": env, "reward": reward}, pool=suite.pool(device))
    except (ValueError, TypeError) as err:  # a world key or value this gdrl does not know
        raise SuiteError(f"suite {suite.name}: its world does not fit this gdrl ({err})") from err


def run_bench(
    contender: Contender,
    suites: list[Suite],
    out_dir: str | Path,
    *,
    set_name: str = "",
    device="cpu",
    plot_episodes: int = 0,
    command: str | None = None,
) -> dict[str, Any]:
    """Scores ``contender`` on ``suites``; writes ``bench.json``, ``bench.md`` and a folder per
    suite into ``out_dir``; returns what ``bench.json`` holds. ``command``: the command line
    that ran it, for the board."""
    from gdrl import __version__

    out_dir = Path(out_dir)
    record = {
        "format": BENCH_FORMAT,
        "gdrl_version": __version__,
        "set": set_name,
        "agent": {"name": contender.name, "kind": contender.kind, **contender.facts},
        "command": command,
        "suites": {},
    }
    for suite in suites:
        record["suites"][suite.name] = _run_suite(contender, suite, out_dir, device, plot_episodes)
    (out_dir / "bench.json").write_text(json.dumps(record, indent=1))
    (out_dir / "bench.md").write_text(summary_row(record))
    return record


def _run_suite(contender, suite: Suite, out_dir: Path, device, plot_episodes) -> dict[str, Any]:
    from gdrl.evaluate import EvalOptions, evaluate_env

    began = time.perf_counter()
    env = suite_env(contender.cfg, suite, device)
    policy = contender.build(env, suite)
    world = suite.meta["world"]
    opts = EvalOptions(
        episodes=suite.num_episodes,
        max_steps=int(world["max_steps"]),  # the env's seed is the world's, set in suite_env
        plot_episodes=min(plot_episodes, suite.num_episodes),
    )
    facts = {"suite": suite.name, "suite_hash": suite.hash, "variant": contender.name}
    title = f"{contender.name} on {suite.name}"
    folder = out_dir / suite.name
    summary = evaluate_env(env, policy, contender.cfg, folder, opts, facts, title)
    episodes = json.loads((folder / "eval.json").read_text())["episodes"]
    return {
        "hash": suite.hash,
        "episodes": suite.num_episodes,
        "wall_s": round(time.perf_counter() - began, 2),
        "summary": summary,
        "rows": episodes,
    }


def summary_row(record: dict[str, Any]) -> str:
    """Markdown: the contender's safe success on each suite, one row."""
    names = list(record["suites"])
    cells = [f"{record['suites'][n]['summary']['safe_success_rate']:.3f}" for n in names]
    return "\n".join(
        [
            f"| agent | {' | '.join(names)} |",
            "|---|" + "---:|" * len(names),
            f"| {record['agent']['name']} | {' | '.join(cells)} |",
            "",
        ]
    )

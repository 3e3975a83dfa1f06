"""Freezing a suite from its recipe: ``python -m gdrl.bench.freeze NAME [NAME ...]``.

A recipe (``gdrl/bench/suites/recipes.yaml``) is a list of Hydra overrides of
``conf/evaluate.yaml``, a number of episodes, a held-out ``scenario_seed`` and an env ``seed``.
Freezing composes that config, draws the episodes as :func:`gdrl.evaluate` would (floor plans
checked by the lattice), and writes them, with the world they are scored in, as
``gdrl/bench/suites/NAME.npz``. An existing suite is never overwritten: a new version is a
new name.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import yaml
from omegaconf import DictConfig, OmegaConf

from gdrl.bench.checks import read_suite, write_suite
from gdrl.bench.suite import END_RULES, WORLD_KEYS, Suite, SuiteError, suite_from_pool

__all__ = ["CONF_DIR", "RECIPES", "SUITES_DIR", "compose", "freeze", "recipes"]

SUITES_DIR = Path(__file__).resolve().parent / "suites"
RECIPES = SUITES_DIR / "recipes.yaml"
CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


def recipes(path: str | Path = RECIPES) -> dict[str, dict[str, Any]]:
    """The recipes of ``path``, each with its defaults (``scenario_seed`` 100000, ``seed`` 0)."""
    raw = yaml.safe_load(Path(path).read_text()) or {}
    out = {}
    for name, recipe in raw.items():
        recipe = {"overrides": [], "scenario_seed": 100000, "seed": 0, **recipe}
        if not isinstance(recipe.get("episodes"), int) or recipe["episodes"] < 1:
            raise SuiteError(f"recipe {name} in {path}: 'episodes' must be a positive integer")
        out[name] = recipe
    return out


def compose(overrides: list[str], config_name: str = "evaluate") -> DictConfig:
    """``conf/<config_name>.yaml`` with ``overrides``, as the command line would compose it."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides))


def freeze(name: str, recipe: dict[str, Any]) -> Suite:
    """The suite ``name`` drawn from ``recipe`` (see the module docstring)."""
    from gdrl import __version__
    from gdrl.envs.factory import guide_dog_env, make_episode_set_env

    cfg = compose([*recipe["overrides"], "env.lidar.compile=false"])
    env = make_episode_set_env(
        cfg,
        episodes=int(recipe["episodes"]),
        scenario_seed=int(recipe["scenario_seed"]),
        seed=int(recipe["seed"]),
        device="cpu",
    )
    node = OmegaConf.to_container(cfg.env, resolve=True)
    world = {k: node[k] for k in WORLD_KEYS if node.get(k) is not None}
    world["seed"] = int(recipe["seed"])  # the people's draws and the sensor noise
    if not world["pedestrians"].get("count"):  # no people: their settings mean nothing here
        world["pedestrians"] = {"count": 0}
    meta = {
        "name": name,
        "description": str(recipe.get("description", "")),
        "world": world,
        "reward": {k: bool(cfg.reward[k]) for k in END_RULES},
        "recipe": recipe,
        "gdrl_version": __version__,
    }
    return suite_from_pool(guide_dog_env(env).pool, meta)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gdrl.bench.freeze", description=__doc__)
    parser.add_argument("names", nargs="*", help="recipes to freeze (default: every new one)")
    parser.add_argument("--out", type=Path, default=SUITES_DIR, help="where the files go")
    args = parser.parse_args(argv)
    known = recipes()
    unknown = sorted(set(args.names) - set(known))
    if unknown:
        print(f"error: no recipe {unknown} in {RECIPES}", file=sys.stderr)
        return 2
    for name in args.names or list(known):
        path = args.out / f"{name}.npz"
        if path.exists():
            print(f"{name}: {path} exists ({read_suite(path).hash[:19]}...); kept")
            continue
        suite = freeze(name, known[name])
        write_suite(suite, path)
        print(f"{name}: {suite.num_episodes} episodes -> {path} ({path.stat().st_size} B)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

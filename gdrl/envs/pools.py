"""What a :class:`~gdrl.envs.guide_dog.GuideDogEnv` builds from its scenario: drawing a pool of
episodes with the env's settings, taking a pool with the people and the start scans built from
it, and having its episodes checked feasible.

The check is a planner's, a floor above the env (:mod:`gdrl.baselines.feasibility`, the lattice),
so the env does not import it: the planner registers itself in :data:`FEASIBILITY_ORACLES`, and
``import gdrl`` imports it."""

from __future__ import annotations

from gdrl.envs.crowd import Crowd
from gdrl.world.pool import ScenarioPool
from gdrl.world.scenarios import GENERATED, build_pool

__all__ = ["FEASIBILITY_ORACLES", "ROUTE_PLANNERS", "ScenarioPools"]

# name -> oracle(env, mode): checks the env's pool, replaces what fails, returns its report
FEASIBILITY_ORACLES: dict = {}
# env.route -> planner(env): gives the env's pool local targets along its routes, returns a report
ROUTE_PLANNERS: dict = {}


class ScenarioPools:
    """The env's pool of episodes: a mixin of :class:`~gdrl.envs.guide_dog.GuideDogEnv`."""

    @property
    def pool_seed(self) -> int:
        cfg = self.config
        return cfg.seed if cfg.scenario_seed is None else cfg.scenario_seed

    def draw_pool(self, scenario: str, pool_size: int, seed: int) -> ScenarioPool:
        """A pool of ``scenario`` with this env's settings (what a replacement draw needs too)."""
        cfg = self.config
        return build_pool(
            scenario,
            pair=self._pair_template,
            pool_size=pool_size,
            seed=seed,
            map_size=cfg.map_size,
            resolution=cfg.resolution,
            safety_margin=cfg.safety_margin,
            start_clearance=cfg.start_clearance,
            target_spacing=cfg.target_spacing,
            **{name: getattr(cfg, name) for name in GENERATED},
            mixture=cfg.mixture,
            map_file=cfg.map_file,
            start=cfg.start,
            goal=cfg.goal,
            device=self.device,
        )

    def use_pool(self, pool: ScenarioPool) -> None:
        """Makes ``pool`` the episodes worlds draw from, with what is built from it: the people
        and the scans at the episodes' starts. Worlds take it at their next reset."""
        cfg = self.config
        self.pool = pool
        self.crowd = None  # env.pedestrians.count = 0: a static world
        if cfg.pedestrians.count:
            routes = cfg.pedestrians.routes
            along = routes == "path" or (routes == "auto" and cfg.scenario == "corridor")
            along = along and cfg.pedestrians.layout == "free"
            people = (cfg.pedestrians, pool, cfg.worlds, self.device, cfg.robot)
            self.crowd = Crowd(*people, along_path=along, backend=cfg.backend)
        # The scan at each episode's start is a constant: cast once, so a partial reset is a gather.
        self._start_scans = self._scan(pool.start, pool.map_index, noise=False)

    def check_feasibility(self, mode: str):
        """Runs the registered oracle on the pool (``env.feasibility`` ``mode``); ``None`` with
        ``none`` or when it checks nothing."""
        if self.config.route != "grid":  # a route along a plan: every episode needs one
            self._route_planner(self.config.route)  # fail before the oracle's minutes, not after
            if mode == "none":
                raise ValueError(
                    f"env.route={self.config.route} routes along the lattice oracle's plans: "
                    "a drawn pool needs env.feasibility auto or all, not none"
                )
            mode = "all"
        if mode == "none":
            return None
        if "lattice" not in FEASIBILITY_ORACLES:
            raise RuntimeError(
                f"env.feasibility={mode}: no feasibility oracle is registered "
                "(import gdrl.baselines.feasibility), or set env.feasibility=none"
            )
        return FEASIBILITY_ORACLES["lattice"](self, mode)

    def plan_routes(self, route: str):
        """Gives the pool local targets along ``route``'s routes (``env.route``) with the
        registered planner; ``None`` with ``grid``, the targets the pool was built with."""
        if route == "grid":
            return None
        return self._route_planner(route)(self)

    @staticmethod
    def _route_planner(route: str):
        if route not in ROUTE_PLANNERS:
            raise RuntimeError(
                f"env.route={route}: no route planner is registered "
                "(import gdrl.baselines.routes), or set env.route=grid"
            )
        return ROUTE_PLANNERS[route]

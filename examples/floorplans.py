"""Draws generated floor plans (``scenario=floorplan``) with each episode's global path, and
optionally writes them as ROS map_server maps, to train on as a directory (``env.map_file``).

    python examples/floorplans.py --out docs/world_floorplans.png
    python examples/floorplans.py --episodes 4 --ros-dir /tmp/buildings   # then, to train on them:
    python -m gdrl.train env.scenario=map env.map_file=/tmp/buildings
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from PIL import Image

from gdrl import GuideDogEnv
from gdrl.world.difficulty import LEVELS


def save_ros_map(occupied: np.ndarray, resolution: float, path: Path) -> None:
    """``occupied`` ``(H, W)`` (row 0 at the bottom) as ``path``.yaml + .pgm, as map_saver."""
    pixels = np.where(occupied[::-1], 0, 254).astype(np.uint8)
    Image.fromarray(pixels, mode="L").save(path.with_suffix(".pgm"))
    path.with_suffix(".yaml").write_text(
        f"image: {path.with_suffix('.pgm').name}\nresolution: {resolution}\n"
        "origin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--seed", type=int, default=100000)
    parser.add_argument("--map-size", type=int, default=100, help="[cells] a side, at 0.2 m")
    parser.add_argument("--out", type=Path, default=None, help="PNG of the plans")
    parser.add_argument("--ros-dir", type=Path, default=None, help="write the maps here")
    args = parser.parse_args()
    env = GuideDogEnv(
        batch_size=[1],
        scenario="floorplan",
        pool_size=args.episodes,
        scenario_seed=args.seed,
        map_size=[args.map_size, args.map_size],
    )
    pool = env.pool
    print(env.feasibility)
    if args.ros_dir is not None:
        args.ros_dir.mkdir(parents=True, exist_ok=True)
        for e in range(pool.num_episodes):  # a handful of maps
            occupied = pool.grids.occupied[pool.map_index[e]].numpy()
            save_ros_map(occupied, pool.grids.resolution, args.ros_dir / f"building_{e}")
    if args.out is not None:
        cols = min(3, pool.num_episodes)
        rows = -(-pool.num_episodes // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 4 * rows), squeeze=False)
        x0, x1, y0, y1 = pool.grids.extent
        for e, ax in enumerate(axes.flat):
            ax.axis("off")
            if e >= pool.num_episodes:
                continue
            occupied = pool.grids.occupied[pool.map_index[e]].numpy()
            ax.imshow(occupied, origin="lower", cmap="Greys", extent=(x0, x1, y0, y1))
            path = pool.paths[e]
            ax.plot(path[:, 0], path[:, 1], "-", color="tab:green", lw=1.5)
            ax.plot(*pool.start[e, :2].tolist(), "o", color="tab:blue")
            ax.plot(*pool.goal[e].tolist(), "*", color="tab:red", ms=12)
            level = LEVELS[int(pool.difficulty[e])]
            ax.set_title(
                f"{pool.path_length[e]:.0f} m, {int(pool.sharp_turns[e])} sharp turns "
                f"({level}), narrowest {pool.narrowest[e]:.1f} m",
                fontsize=9,
            )
        fig.tight_layout()
        fig.savefig(args.out, dpi=90)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

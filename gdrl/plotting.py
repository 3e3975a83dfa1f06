"""Figures in the paper's style. Fig. 6: robot (yellow) and follower (red) paths over the map,
obstacles gray, inflated zones dotted, local targets as green stars."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display is assumed
import matplotlib.pyplot as plt
import numpy as np

from gdrl.world.scenarios import ScenarioPool

__all__ = ["TrajectoryRecord", "animate_trajectory", "plot_curve", "plot_trajectories"]


@dataclass
class TrajectoryRecord:
    """One episode to draw: its pool episode, robot and follower paths ``(T, 2)``, how it ended and
    the step of the follower's first contact (its pose there gets a red cross)."""

    episode: int
    robot_xy: np.ndarray
    follower_xy: np.ndarray
    outcome: str = ""
    label: str = ""
    follower_contact: int | None = None
    pedestrian_xy: np.ndarray | None = None  # (T, N, 2) with pedestrians

    def __post_init__(self) -> None:
        self.episode = int(self.episode)
        self.robot_xy = np.asarray(self.robot_xy)
        self.follower_xy = np.asarray(self.follower_xy)
        if self.pedestrian_xy is not None:
            self.pedestrian_xy = np.asarray(self.pedestrian_xy).reshape(len(self.robot_xy), -1, 2)

    @classmethod
    def from_payload(cls, path: dict, label: str = "") -> TrajectoryRecord:
        """A path as ``eval.json`` keeps it (see :func:`gdrl.evaluation.eval_payload`)."""
        return cls(
            path["episode"],
            path["robot_xy"],
            path["follower_xy"],
            path["outcome"],
            label,
            path.get("follower_contact_step"),
            path.get("pedestrian_xy"),
        )


def _free_extent(pool: ScenarioPool, map_id: int, paths, margin: float = 1.0):
    """The map's free space and the paths, plus ``margin`` [m]: corridors fill a small part."""
    grids = pool.grids
    x0, x1, y0, y1 = grids.extent
    free = ~grids.occupied[map_id].cpu().numpy()
    rows, cols = np.nonzero(free)
    if rows.size == 0:
        return x0, x1, y0, y1
    xs = [x0 + cols.min() * grids.resolution, x0 + (cols.max() + 1) * grids.resolution]
    ys = [y0 + rows.min() * grids.resolution, y0 + (rows.max() + 1) * grids.resolution]
    for p in paths:
        if len(p):
            xs += [p[:, 0].min(), p[:, 0].max()]
            ys += [p[:, 1].min(), p[:, 1].max()]
    return (
        max(min(xs) - margin, x0),
        min(max(xs) + margin, x1),
        max(min(ys) - margin, y0),
        min(max(ys) + margin, y1),
    )


def _save(fig, path: str | Path) -> Path:
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _draw_map(ax, pool: ScenarioPool, map_id: int) -> None:
    grids = pool.grids
    x0, x1, y0, y1 = grids.extent
    occupied = grids.occupied[map_id].cpu().numpy()
    inflated = grids.inflated[map_id].cpu().numpy()
    ax.imshow(
        occupied,
        origin="lower",
        extent=(x0, x1, y0, y1),
        cmap="Greys",
        vmin=0,
        vmax=1.6,
        interpolation="nearest",
    )
    h, w = occupied.shape
    xs = x0 + (np.arange(w) + 0.5) * grids.resolution
    ys = y0 + (np.arange(h) + 0.5) * grids.resolution
    ax.contour(
        xs,
        ys,
        inflated.astype(float),
        levels=[0.5],
        colors="dimgray",
        linestyles=":",
        linewidths=1.0,
    )


def plot_trajectories(
    pool: ScenarioPool,
    records: Sequence[TrajectoryRecord],
    path: str | Path,
    *,
    title: str = "",
    columns: int = 2,
    zoom: bool = True,
) -> Path:
    """One panel per record: map, global path, local targets, robot and follower paths; ``zoom``
    crops each panel to the map's free space (and the paths)."""
    if not records:
        raise ValueError("plot_trajectories needs at least one record")
    rows = int(np.ceil(len(records) / columns))
    cols = min(columns, len(records))
    x0, x1, y0, y1 = pool.grids.extent
    extents = [
        _free_extent(pool, int(pool.map_index[r.episode]), (r.robot_xy, r.follower_xy))
        if zoom
        else (x0, x1, y0, y1)
        for r in records
    ]
    aspect = max((e[3] - e[2]) / (e[1] - e[0]) for e in extents)
    panel_h = 5.2 * aspect + 0.6  # panels follow the (cropped) maps' aspect
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, panel_h * rows), squeeze=False)
    for ax in axes.flat[len(records) :]:
        ax.axis("off")
    for ax, rec, extent in zip(axes.flat, records, extents, strict=False):
        map_id = int(pool.map_index[rec.episode])
        _draw_map(ax, pool, map_id)
        route = pool.paths[rec.episode]
        ax.plot(route[:, 0], route[:, 1], color="tab:green", lw=0.8, alpha=0.5, label="global path")
        n = int(pool.num_targets[rec.episode])
        targets = pool.targets[rec.episode, :n].cpu().numpy()
        ax.scatter(
            targets[:, 0],
            targets[:, 1],
            marker="*",
            s=110,
            color="limegreen",
            edgecolors="darkgreen",
            linewidths=0.6,
            zorder=4,
            label="local targets",
        )
        _draw_pedestrians(ax, rec.pedestrian_xy)
        ax.plot(rec.follower_xy[:, 0], rec.follower_xy[:, 1], color="red", lw=1.8, label="follower")
        ax.plot(rec.robot_xy[:, 0], rec.robot_xy[:, 1], color="gold", lw=2.2, label="robot")
        ax.scatter(*rec.robot_xy[0], color="gold", edgecolors="k", s=40, zorder=5)
        if rec.outcome:
            ax.scatter(
                *rec.robot_xy[-1],
                marker="X" if "collision" in rec.outcome else "o",
                color="k",
                s=50,
                zorder=5,
            )
        if rec.follower_contact is not None and rec.follower_contact < len(rec.follower_xy):
            ax.scatter(
                *rec.follower_xy[rec.follower_contact],
                marker="X",
                color="red",
                edgecolors="k",
                s=70,
                zorder=6,
                label="follower contact",
            )
        ax.set_title(
            " ".join(s for s in (rec.label, f"episode {rec.episode}", rec.outcome) if s), fontsize=9
        )
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    axes.flat[0].legend(loc="upper right", fontsize=7, framealpha=0.8)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def _draw_pedestrians(ax, pedestrian_xy) -> None:
    """Pedestrians as in Fig. 6: red rectangles where they are at the end, their paths dashed."""
    if pedestrian_xy is None or pedestrian_xy.size == 0:
        return
    for k in range(pedestrian_xy.shape[1]):  # a few pedestrians per picture
        ax.plot(*pedestrian_xy[:, k].T, color="tab:red", lw=0.6, ls="--", alpha=0.6)
    end = pedestrian_xy[-1]
    ax.scatter(
        end[:, 0], end[:, 1], marker="s", s=60, color="tab:red", zorder=4, label="pedestrians"
    )


def plot_curve(
    x: Sequence[float],
    y: Sequence[float],
    path: str | Path,
    *,
    xlabel: str,
    ylabel: str,
    title: str,
    smooth: int = 10,
) -> Path:
    """A training curve with a moving average (paper Figs. 7 and 8)."""
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ax.plot(x, y, color="tab:orange", alpha=0.35, lw=1)
    if len(y) >= smooth > 1:
        kernel = np.ones(smooth) / smooth
        ax.plot(x[smooth - 1 :], np.convolve(y, kernel, mode="valid"), color="tab:orange", lw=2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def animate_trajectory(
    pool: ScenarioPool, record: TrajectoryRecord, path: str | Path, *, fps: int = 8
) -> Path:
    """An animation of one episode (matplotlib's ``FuncAnimation``): the map as in Fig. 6, the
    robot and follower paths growing, the cane between them. ``.gif`` uses Pillow's writer;
    ``.mp4`` needs ffmpeg on the PATH."""
    from matplotlib import animation

    path = Path(path)
    if path.suffix not in (".gif", ".mp4"):
        raise ValueError(f"animation format must be .gif or .mp4, got {path.name!r}")
    if path.suffix == ".mp4" and not animation.FFMpegWriter.isAvailable():
        raise RuntimeError("an .mp4 needs ffmpeg on the PATH; write a .gif instead")
    if fps < 1:
        raise ValueError(f"fps must be >= 1, got {fps}")
    map_id = int(pool.map_index[record.episode])
    x0, x1, y0, y1 = _free_extent(pool, map_id, (record.robot_xy, record.follower_xy))
    fig, ax = plt.subplots(figsize=(5.2, 5.2 * (y1 - y0) / (x1 - x0) + 0.6))
    _draw_map(ax, pool, map_id)
    n = int(pool.num_targets[record.episode])
    targets = pool.targets[record.episode, :n].cpu().numpy()
    ax.scatter(targets[:, 0], targets[:, 1], marker="*", s=110, color="limegreen", zorder=4)
    (robot_line,) = ax.plot([], [], color="gold", lw=2.2, label="robot")
    (follower_line,) = ax.plot([], [], color="red", lw=1.8, label="follower")
    (cane,) = ax.plot([], [], color="k", lw=1.0, label="cane")
    crowd = record.pedestrian_xy
    people = ax.scatter([], [], marker="s", s=60, color="tab:red", zorder=4, label="pedestrians")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=7)
    title = ax.set_title("", fontsize=9)
    robot, follower = record.robot_xy, record.follower_xy

    def draw(k):
        robot_line.set_data(robot[: k + 1, 0], robot[: k + 1, 1])
        follower_line.set_data(follower[: k + 1, 0], follower[: k + 1, 1])
        cane.set_data([robot[k, 0], follower[k, 0]], [robot[k, 1], follower[k, 1]])
        if crowd is not None and crowd.size:
            people.set_offsets(crowd[min(k, len(crowd) - 1)])
        end = f", {record.outcome}" if k == len(robot) - 1 and record.outcome else ""
        title.set_text(f"episode {record.episode}, step {k}{end}")
        return robot_line, follower_line, cane, people, title

    frames = min(len(robot), len(follower))
    movie = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = (
        animation.PillowWriter(fps=fps)
        if path.suffix == ".gif"
        else animation.FFMpegWriter(fps=fps)
    )
    movie.save(path, writer=writer, dpi=80)
    plt.close(fig)
    return path

"""Loading a ROS ``map_server`` map: a YAML file naming a PGM/PNG image.

Follows map_server's semantics (``map_server/src/image_loader.cpp`` in ROS 1, the same in Nav2):

* ``image``: path, relative to the YAML file;
* ``resolution`` [m/pixel]; ``origin: [x, y, yaw]``, the pose of the lower-left pixel;
* ``negate``; ``occupied_thresh``, ``free_thresh``; ``mode``: ``trinary`` (default), ``scale`` or ``raw``.

In ``trinary`` and ``scale`` modes a pixel's occupancy probability is ``p = (255 - value) / 255``
(``value / 255`` when ``negate``); ``p > occupied_thresh`` is occupied, ``p < free_thresh`` is free,
anything between is unknown. In ``raw`` mode the value itself is the occupancy (0..100, -1/255
unknown). Unknown cells are never driven through: gdrl counts them as occupied. Like map_server
and most of ROS, gdrl ignores the origin's yaw (a non-zero yaw is logged as a warning).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

__all__ = ["MapFileError", "RosMap", "load_ros_map", "map_paths", "stack_maps"]

log = logging.getLogger(__name__)

# A map may come from someone else: its YAML and its image are sized before they are parsed or
# decoded (8192 x 8192 pixels: 410 m a side at 5 cm)
MAX_YAML_BYTES = 1 << 20
MAX_MAP_PIXELS = 1 << 26


class MapFileError(ValueError):
    """A map file that is missing or malformed; the message names the file and what is wrong."""


@dataclass(frozen=True)
class RosMap:
    """A loaded map: ``occupied`` is ``(H, W)`` bool with row 0 at the bottom (``origin``'s row)."""

    occupied: np.ndarray
    resolution: float
    origin: tuple[float, float]
    source: Path


def _number(meta: dict, key: str, path: Path, default=None) -> float:
    value = meta.get(key, default)
    if value is None:
        raise MapFileError(f"{path}: missing '{key}'")
    if not _is_number(value):
        raise MapFileError(f"{path}: '{key}' must be a number, got {str(value)[:40]}")
    return float(value)


def _is_number(value) -> bool:
    """A bool is no number, nor is an integer no float can hold."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        float(value)
    except OverflowError:
        return False
    return True


def load_ros_map(yaml_path: str | Path) -> RosMap:
    """Reads a map_server YAML and its image; raises :class:`MapFileError` naming the file."""
    path = Path(yaml_path).expanduser()
    if not path.is_file():
        raise MapFileError(f"env.map_file: {path} does not exist")
    if path.stat().st_size > MAX_YAML_BYTES:
        raise MapFileError(f"{path}: larger than a map YAML's {MAX_YAML_BYTES} bytes")
    try:
        meta = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise MapFileError(f"{path}: not valid YAML ({err})") from err
    if not isinstance(meta, dict):
        raise MapFileError(f"{path}: expected a mapping with 'image', 'resolution', 'origin'")
    if "image" not in meta or not isinstance(meta["image"], str):
        raise MapFileError(f"{path}: missing 'image' (the PGM/PNG file name)")
    resolution = _number(meta, "resolution", path)
    if not 0 < resolution < math.inf:
        raise MapFileError(f"{path}: 'resolution' must be > 0 [m/pixel], got {resolution}")
    origin = meta.get("origin")
    if (
        not isinstance(origin, list | tuple)
        or len(origin) != 3
        or not all(_is_number(v) and math.isfinite(v) for v in origin)
    ):
        raise MapFileError(f"{path}: 'origin' must be [x, y, yaw], finite, got {str(origin)[:80]}")
    if origin[2] != 0:
        log.warning("%s: origin yaw %s ignored, as map_server does", path, origin[2])
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise MapFileError(f"{path}: 'negate' must be 0 or 1, got {negate!r}")
    occupied_thresh = _number(meta, "occupied_thresh", path, 0.65)
    free_thresh = _number(meta, "free_thresh", path, 0.196)
    if not 0 <= free_thresh <= occupied_thresh <= 1:
        raise MapFileError(
            f"{path}: need 0 <= free_thresh <= occupied_thresh <= 1, "
            f"got free_thresh={free_thresh}, occupied_thresh={occupied_thresh}"
        )
    mode = meta.get("mode", "trinary")
    if mode not in ("trinary", "scale", "raw"):
        raise MapFileError(f"{path}: 'mode' must be trinary, scale or raw, got {mode!r}")

    image_path = (path.parent / meta["image"]).resolve()
    if not image_path.is_file():
        raise MapFileError(f"{path}: image {image_path} does not exist")
    try:
        with Image.open(image_path) as image:
            if image.width * image.height > MAX_MAP_PIXELS:  # known from the header alone
                raise MapFileError(
                    f"{image_path}: {image.width} x {image.height} pixels, more than a map's "
                    f"{MAX_MAP_PIXELS}"
                )
            image.load()  # decode now: a truncated file fails here, not later
            pixels = np.asarray(image.convert("L") if image.mode != "L" else image)
    except MapFileError:
        raise
    # PIL raises ValueError for a malformed header (a PGM's size that is not a number)
    except (OSError, ValueError, UnidentifiedImageError, Image.DecompressionBombError) as err:
        raise MapFileError(f"{image_path}: cannot read the map image ({err})") from err
    if pixels.ndim != 2 or min(pixels.shape) < 2:
        raise MapFileError(
            f"{image_path}: expected a 2-D image of at least 2 x 2, got {pixels.shape}"
        )

    values = pixels.astype(np.float64)
    if mode == "raw":
        occupied = (values > occupied_thresh * 100) | (values > 100)  # >100 covers the 255 unknown
    else:
        p = values / 255.0 if negate else (255.0 - values) / 255.0
        occupied = ~(p < free_thresh)  # occupied and unknown both block
    # Image row 0 is the top of the map; the grid's row 0 is the bottom (the origin's row).
    return RosMap(
        occupied=np.ascontiguousarray(occupied[::-1]),
        resolution=resolution,
        origin=(float(origin[0]), float(origin[1])),
        source=path,
    )


def map_paths(spec: str | Path) -> list[Path]:
    """The map YAMLs ``env.map_file`` names: one file, or every ``*.yaml`` and ``*.yml`` in a
    directory (sorted by name); raises :class:`MapFileError` when there are none."""
    path = Path(spec).expanduser()
    if path.is_dir():
        found = sorted([*path.glob("*.yaml"), *path.glob("*.yml")])
        if not found:
            raise MapFileError(f"env.map_file: the directory {path} holds no *.yaml map")
        return found
    return [path]


def stack_maps(maps: list[RosMap]) -> np.ndarray:
    """``(K, H, W)``: the maps' grids, each padded to the largest with occupied cells above
    and to the right, so that every map's lower-left pixel is at one origin. The maps must
    share a resolution (:class:`MapFileError` names the first that does not)."""
    resolution = maps[0].resolution
    for ros in maps[1:]:
        if not math.isclose(ros.resolution, resolution, rel_tol=1e-9):
            raise MapFileError(
                f"{ros.source}: resolution {ros.resolution} m/pixel differs from "
                f"{maps[0].source}'s {resolution}; maps trained on together must share one"
            )
    h = max(m.occupied.shape[0] for m in maps)
    w = max(m.occupied.shape[1] for m in maps)
    grids = np.ones((len(maps), h, w), dtype=bool)
    for k, ros in enumerate(maps):  # a handful of map files, once per pool
        rows, cols = ros.occupied.shape
        grids[k, :rows, :cols] = ros.occupied
    return grids

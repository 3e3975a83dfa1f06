"""Helpers shared by the test modules: small grids and ROS maps, and the real Hydra configs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from hydra import compose, initialize_config_dir
from PIL import Image

from gdrl.sim.grid import GridStack

CONF = str(Path(__file__).resolve().parents[1] / "conf")

# a seconds-long training run (conf/debug/tiny.yaml)
TINY = ["debug=tiny"]


def composed(*overrides: str, config_name: str = "train"):
    """A primary config of conf/ (``train``, ``evaluate``, ``demo``) with ``overrides``."""
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose(config_name=config_name, overrides=list(overrides))


def pytest_collection_modifyitems(config, items):
    if torch.cuda.is_available():
        return
    skip = pytest.mark.skip(reason="needs CUDA")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip)


def room_image(h=120, w=160):
    """Top row first, as in an image: a walled room with a pillar in the top-left quarter."""
    img = np.zeros((h, w), dtype=bool)
    img[[0, -1], :] = True
    img[:, [0, -1]] = True
    img[10:30, 20:40] = True
    return img


def open_grid(h: int = 100, w: int = 100, wall: bool = True) -> np.ndarray:
    grid = np.zeros((h, w), dtype=bool)
    if wall:
        grid[[0, -1], :] = True
        grid[:, [0, -1]] = True
    return grid


def stack(*grids: np.ndarray, resolution: float = 0.2, **kw) -> GridStack:
    return GridStack.from_numpy(np.stack(grids), resolution=resolution, **kw)


def write_ros_map(
    tmp_path,
    occupied_rows_top_first: np.ndarray,
    *,
    resolution=0.1,
    origin=(0.0, 0.0, 0.0),
    name="map",
    image_ext="pgm",
    **meta,
) -> str:
    """A map_server pair: occupied pixels black (0), free white (254), as map_saver writes them."""
    pixels = np.where(occupied_rows_top_first, 0, 254).astype(np.uint8)
    image_path = tmp_path / f"{name}.{image_ext}"
    Image.fromarray(pixels, mode="L").save(image_path)
    data = {
        "image": image_path.name,
        "resolution": resolution,
        "origin": list(origin),
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    data.update(meta)
    yaml_path = tmp_path / f"{name}.yaml"
    yaml_path.write_text(yaml.safe_dump(data))
    return str(yaml_path)

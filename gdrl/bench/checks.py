"""Reading and writing suite files as data: sizes checked before anything is inflated, every
array's dtype, shape and range checked, the content hash recomputed.

A suite may come from someone else, so reading one never unpickles (``allow_pickle=False``),
refuses members larger than :data:`MAX_MEMBER_BYTES` uncompressed (a zip bomb), and reports
the first thing that is wrong as one :class:`~gdrl.bench.suite.SuiteError` naming the file.
"""

from __future__ import annotations

import json
import math
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from gdrl.bench.suite import END_RULES, FORMAT, WORLD_KEYS, Suite, SuiteError, content_hash

__all__ = ["MAX_FILE_BYTES", "MAX_MEMBER_BYTES", "read_suite", "write_suite"]

MAX_FILE_BYTES = 64 << 20  # a suite file on disk
MAX_MEMBER_BYTES = 256 << 20  # one array, inflated
MAX_MAP_CELLS = 1 << 26  # one map (8192 x 8192 cells), as a ROS map's image
MAX_CELLS = 1 << 28  # all the maps: the env builds float fields of each
NAME = re.compile(r"^[a-z0-9_]+-v[0-9]+$")  # random-v1: a new version is a new name

# array -> (dtype, ndim), exactly as a suite is written (little-endian; U: text of any width)
ARRAYS = {
    "occupied_bits": ("|u1", 1),
    "map_index": ("<i8", 1),
    "start": ("<f4", 2),
    "goal": ("<f4", 2),
    "targets": ("<f4", 3),
    "num_targets": ("<i8", 1),
    "path_length": ("<f4", 1),
    "path_points": ("<f4", 2),
    "path_offsets": ("<i8", 1),
    "walkways": ("<f4", 4),
    "num_walkways": ("<i8", 1),
    "scenario": ("U", 1),
    "narrowest": ("<f4", 1),
    "sharp_turns": ("<i8", 1),
    "difficulty": ("<i8", 1),
}
META = {  # key -> type
    "format": str,
    "name": str,
    "description": str,
    "world": dict,
    "reward": dict,
    "recipe": dict,
    "episodes": int,
    "map_shape": list,
    "grid": dict,
    "hash": str,
}


def write_suite(suite: Suite, path: str | Path) -> Path:
    """Writes ``suite`` to ``path`` (``.npz``): the arrays compressed, ``meta`` as JSON text."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, meta=np.array(json.dumps(suite.meta, sort_keys=True)), **suite.arrays)
    return path


def read_suite(path: str | Path) -> Suite:
    """The suite in ``path``, checked; :class:`SuiteError` naming the file otherwise."""
    path = Path(path).expanduser()

    def fail(what: str):
        raise SuiteError(f"suite {path}: {what}")

    if not path.is_file():
        fail("no such file")
    if path.stat().st_size > MAX_FILE_BYTES:
        fail(f"{path.stat().st_size} bytes, more than a suite's {MAX_FILE_BYTES}")
    try:
        members = _read_members(path, fail)
    except SuiteError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:
        fail(f"not a suite file ({_first_line(err)})")
    meta = _meta(members.pop("meta", None), fail)
    _check_arrays(members, meta, fail)
    if content_hash(meta, members) != meta["hash"]:
        fail(f"its content does not match its hash {meta['hash'][:19]}...: it was altered")
    return Suite(meta=meta, arrays=members)


def _read_members(path: Path, fail) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as npz:
        names = set(npz.files)
        if names != {"meta", *ARRAYS}:
            missing, extra = sorted({"meta", *ARRAYS} - names), sorted(names - {"meta", *ARRAYS})
            fail(f"its arrays are not a suite's (missing {missing}, unknown {extra})")
        for info in npz.zip.infolist():
            if info.file_size > MAX_MEMBER_BYTES:
                fail(f"{info.filename} inflates to {info.file_size} bytes, over the limit")
            _check_header(npz.zip, info, fail)
        return {name: npz[name] for name in names}


def _check_header(archive: zipfile.ZipFile, info: zipfile.ZipInfo, fail) -> None:
    """An array's header, read before the array: numpy allocates the shape it declares, so a
    header that declares more than the member holds (or objects, which unpickle) is refused."""
    with archive.open(info) as member:
        version = np.lib.format.read_magic(member)
        readers = {
            (1, 0): np.lib.format.read_array_header_1_0,
            (2, 0): np.lib.format.read_array_header_2_0,
        }
        if version not in readers:
            fail(f"{info.filename}: an .npy format {version} a suite is not written in")
        shape, _, dtype = readers[version](member)
    if dtype.hasobject:
        fail(f"{info.filename} holds objects (pickles), not data")
    declared = math.prod(shape) * dtype.itemsize
    if declared > info.file_size:
        fail(f"{info.filename} declares {declared} bytes but holds {info.file_size}")


def _first_line(err: Exception) -> str:
    lines = str(err).strip().splitlines()
    return lines[0][:200] if lines else type(err).__name__


def _meta(raw: np.ndarray | None, fail) -> dict[str, Any]:
    if raw is None or raw.dtype.kind != "U" or raw.ndim != 0:
        fail("'meta' is not a JSON text")
    try:
        meta = json.loads(str(raw))
    except ValueError as err:  # JSONDecodeError, or an integer too long to convert
        fail(f"'meta' is not JSON ({err})")
    if not isinstance(meta, dict):
        fail("'meta' is not a JSON object")
    for key, kind in META.items():
        if not isinstance(meta.get(key), kind) or isinstance(meta.get(key), bool):
            fail(f"meta '{key}' is missing or not a {kind.__name__}")
    if meta["format"] != FORMAT:
        fail(f"format {meta['format']!r}, not {FORMAT!r}")
    if not NAME.match(meta["name"]):
        fail(f"name {meta['name']!r} is not NAME-vN (lower case, digits, _)")
    shape, grid = meta["map_shape"], meta["grid"]
    if len(shape) != 3 or not all(isinstance(n, int) and n >= 1 for n in shape):
        fail(f"map_shape {shape} is not three positive integers (K, H, W)")
    if min(shape[1:]) < 2 or shape[1] * shape[2] > MAX_MAP_CELLS or math.prod(shape) > MAX_CELLS:
        fail(f"map_shape {shape} is smaller than 2 x 2 cells or too large")
    origin = grid.get("origin")
    if not isinstance(origin, list) or len(origin) != 2 or not all(map(_finite, origin)):
        fail(f"grid origin {origin} is not two finite numbers [m]")
    for part, key in (("grid", "resolution"), ("grid", "safety_margin"), ("world", "resolution")):
        value = meta[part].get(key)
        if not _finite(value) or value < (1e-6 if key == "resolution" else 0):
            fail(f"{part} '{key}' is missing or out of range")
    world = meta["world"]
    if not set(world) <= set(WORLD_KEYS) or not set(meta["reward"]) <= set(END_RULES):
        fail(f"a suite sets the world {list(WORLD_KEYS)} and the episode ends {list(END_RULES)}")
    if not all(isinstance(v, bool) for v in meta["reward"].values()):
        fail("the episode-end rules are not true or false")
    if not isinstance(world.get("max_steps"), int) or world["max_steps"] < 1:
        fail("world 'max_steps' is missing or not a positive integer")
    if not isinstance(world.get("scenario"), str):
        fail("world 'scenario' is missing")
    return meta


def _finite(value) -> bool:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer beyond any float
        return False


def _check_arrays(a: dict[str, np.ndarray], meta: dict[str, Any], fail) -> None:
    e, (k, h, w) = meta["episodes"], meta["map_shape"]
    for name, (dtype, ndim) in ARRAYS.items():
        have = a[name].dtype
        if (have.kind != "U" if dtype == "U" else have.str != dtype) or a[name].ndim != ndim:
            fail(f"'{name}' is {have} of {a[name].ndim} dims, not {dtype} of {ndim}")
        if have.kind == "f" and not np.isfinite(a[name]).all() and name != "narrowest":
            fail(f"'{name}' holds values that are not finite")
    rows = {n: a[n].shape[0] for n in ARRAYS if n not in ("occupied_bits", "path_points")}
    rows["path_offsets"] -= 1
    if e < 1 or any(r != e for r in rows.values()):
        fail(f"the arrays' rows {sorted(set(rows.values()))} are not its {e} episodes")
    shapes = {"start": (3,), "goal": (2,), "targets": (2,), "path_points": (2,)}
    for name, tail in shapes.items():
        if a[name].shape[-len(tail) :] != tail:
            fail(f"'{name}' rows are {a[name].shape[1:]}, not {tail}")
    if a["walkways"].shape[2:] != (2, 2):
        fail(f"'walkways' rows are {a['walkways'].shape[1:]}, not (W, 2, 2)")
    if not (a["path_length"] > 0).all():
        fail("'path_length' holds lengths that are not > 0 [m]")
    if a["occupied_bits"].size != (k * h * w + 7) // 8:
        fail(f"'occupied_bits' holds {a['occupied_bits'].size} bytes, not {k} maps of {h} x {w}")
    ranges = {
        "map_index": (0, k - 1),
        "num_targets": (1, a["targets"].shape[1]),
        "num_walkways": (0, a["walkways"].shape[1]),
        "difficulty": (0, 2),
        "sharp_turns": (0, np.iinfo(np.int32).max),
        "path_offsets": (0, a["path_points"].shape[0]),
    }
    for name, (low, high) in ranges.items():
        if a[name].size and (a[name].min() < low or a[name].max() > high):
            fail(f"'{name}' holds values outside [{low}, {high}]")
    offsets = a["path_offsets"]
    if offsets[0] != 0 or np.any(np.diff(offsets) < 0) or offsets[-1] != len(a["path_points"]):
        fail("'path_offsets' do not run up through 'path_points'")

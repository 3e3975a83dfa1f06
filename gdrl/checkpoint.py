"""Checkpoints written atomically (a temporary file renamed over the old one), read as data:
``torch.load(weights_only=True)``, which runs no code a file names.

A checkpoint is a dict: ``config`` (the run's config as plain containers), ``loss`` (the
Q-network's and its target's tensors), and for resuming ``state`` (counters, learning curves),
``optimizer`` and ``buffer`` (the replay buffer as a TensorDict). :func:`load_checkpoint` checks
that shape and names the file and the part that is wrong in one line. A file that pickles other
objects is refused; one of an older gdrl that holds OmegaConf or numpy containers loads with
``trust_checkpoint=true`` (a warning), still under ``weights_only``: no file runs code.
"""

from __future__ import annotations

import os
import pickle
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict

__all__ = ["CheckpointError", "load_checkpoint", "load_loss_state", "save_checkpoint"]


# the learning curves a resumed run continues (gdrl.training.state.LearningCurves)
HISTORY = ("frames", "episode_reward", "success", "updates", "loss")


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable or does not fit the run."""


def _tensordict_from_state(cls, state):
    """tensordict's unpickling of a TensorDict (the replay buffer's storage), for TensorDicts
    only: a checkpoint is data, and may name no other class to build."""
    if cls is not TensorDict:
        raise TypeError(f"a checkpoint may hold TensorDicts, not {cls!r}")
    td = cls.__new__(cls)
    td.__setstate__(state)
    return td


# torch.load(weights_only=True) builds tensors, containers and numbers, never runs a file's code;
# these two let it rebuild the replay buffer's TensorDict, under the name tensordict pickles it by
_SAFE_GLOBALS = [(_tensordict_from_state, "tensordict._reductions._make_td"), TensorDict]


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)  # atomic on POSIX: readers see the old file or the new one
    return path


def load_checkpoint(
    path: str | Path, *, key: str = "resume", trust: bool = False, resume: bool | None = None
) -> dict[str, Any]:
    """The payload of a checkpoint file, checked (:func:`check_payload`); ``key`` is the config
    key that named it, for errors. ``trust`` also rebuilds the OmegaConf and numpy containers
    an older checkpoint may hold (:data:`OLDER_FORMATS`); nothing a file names is ever called
    otherwise. ``resume`` (default:
    ``key == "resume"``) also requires the counters a resumed run needs."""
    path = Path(path).expanduser()
    if not path.is_file():
        raise CheckpointError(f"{key}: checkpoint {path} does not exist")
    try:
        with torch.serialization.safe_globals(_SAFE_GLOBALS):
            payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several kinds for a corrupt or unsafe file
        if not (trust and isinstance(err, pickle.UnpicklingError)):
            raise CheckpointError(_unreadable(key, path, err)) from err
        payload = _load_trusted(path, key)
    check_payload(payload, path, key=key, resume=key == "resume" if resume is None else resume)
    return payload


def _unreadable(key: str, path: Path, err: Exception) -> str:
    reason = str(err).strip().splitlines() or [type(err).__name__]
    line = f"{key}: cannot read checkpoint {path} as data ({reason[-1][:200]})"
    if isinstance(err, pickle.UnpicklingError):
        line += (
            "; if it is a checkpoint of an older gdrl, trust_checkpoint=true also rebuilds "
            "the OmegaConf and numpy containers it may hold"
        )
    return line


# What an older gdrl's checkpoint may hold besides tensors and plain containers: OmegaConf's
# containers and numpy's scalars and arrays, by the names pickle records them under. With
# trust_checkpoint=true these, and only these, may be rebuilt: still under weights_only, so a
# file that names anything else (a function to call) is refused, trusted or not.
OLDER_FORMATS = (
    "builtins.dict",
    "builtins.int",
    "builtins.list",
    "collections.defaultdict",
    "typing.Any",
    "omegaconf.base.ContainerMetadata",
    "omegaconf.base.Metadata",
    "omegaconf.dictconfig.DictConfig",
    "omegaconf.listconfig.ListConfig",
    "omegaconf.nodes.AnyNode",
    "numpy.dtype",
    "numpy.ndarray",
    "numpy._core.multiarray._reconstruct",
    "numpy._core.multiarray.scalar",
)


def _load_trusted(path: Path, key: str) -> Any:
    """An older checkpoint under ``weights_only`` with :data:`OLDER_FORMATS` allowed too; the
    names it needs are read from its pickle without running it."""
    try:
        needed = set(torch.serialization.get_unsafe_globals_in_checkpoint(path))
    except Exception as err:  # not even a pickle
        raise CheckpointError(_unreadable(key, path, err)) from err
    needed -= {"tensordict._reductions._make_td", "tensordict._td.TensorDict"}
    other = sorted(needed - set(OLDER_FORMATS))
    if other:
        raise CheckpointError(
            f"{key}: {path} names {other[:3]}, which no gdrl checkpoint holds: refused, even "
            "with trust_checkpoint=true"
        )
    warnings.warn(
        f"{key}: {path} is an older checkpoint; trust_checkpoint=true rebuilds its "
        f"{sorted(needed)[:3]}... (OmegaConf and numpy containers)",
        stacklevel=3,
    )
    allowed = [*_SAFE_GLOBALS, *_numpy_dtypes(), *(_named(name) for name in sorted(needed))]
    try:
        with torch.serialization.safe_globals(allowed):
            return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:
        raise CheckpointError(_unreadable(key, path, err)) from err


def _numpy_dtypes() -> list:
    """numpy's dtype classes (``numpy.dtypes.Float64DType``, ...), which a pickled array builds
    its dtype with and which no pickle lists as a global."""
    import numpy as np

    kinds = ("bool", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64")
    return [type(np.dtype(k)) for k in (*kinds, "float16", "float32", "float64")]


def _named(name: str):
    """The object ``module.qualname`` of :data:`OLDER_FORMATS` names (no other is imported)."""
    import importlib

    module, _, attribute = name.rpartition(".")
    return getattr(importlib.import_module(module), attribute)


def check_payload(payload: Any, path: Path | str, *, key: str, resume: bool = False) -> None:
    """Raises :class:`CheckpointError`, naming ``path`` and the part, unless ``payload`` is a
    gdrl checkpoint: a dict with a ``config`` mapping (with an ``env`` node) and a ``loss``
    mapping of names to tensors; with ``resume``, ``optimizer`` and ``egreedy`` mappings and
    ``state`` with integer ``frames`` and ``updates`` and a ``history`` of learning curves."""

    def fail(what: str):
        raise CheckpointError(f"{key}: {path} is not a gdrl checkpoint: {what}")

    if not isinstance(payload, Mapping):
        fail(f"it holds a {type(payload).__name__}, not a dict")
    for part in ("config", "loss", *(("state", "optimizer", "egreedy") if resume else ())):
        if not isinstance(payload.get(part), Mapping):
            fail(f"'{part}' is missing" if part not in payload else f"'{part}' is not a mapping")
    if not isinstance(payload["config"].get("env"), Mapping):
        fail("its 'config' has no 'env' node")
    bad = [k for k, v in payload["loss"].items() if not isinstance(v, torch.Tensor)]
    if bad or not payload["loss"]:
        fail(f"'loss' entries {bad[:3]} are not tensors" if bad else "'loss' is empty")
    if resume:
        state = payload["state"]
        counters = [state.get(n) for n in ("frames", "updates")]
        if not all(isinstance(c, int) and c >= 0 for c in counters):
            fail("'state' lacks non-negative integer 'frames' and 'updates'")
        history = state.get("history")
        if not isinstance(history, Mapping) or not set(history) <= set(HISTORY):
            fail(f"'state' has no 'history' mapping of {list(HISTORY)}")
        if not all(isinstance(v, list) for v in history.values()):
            fail("'state' 'history' entries are not lists")


def load_loss_state(loss: torch.nn.Module, payload: dict[str, Any], *, what: str) -> None:
    """Loads the Q-network and its target from ``payload``; ``what`` names the mismatch."""
    try:
        loss.load_state_dict(payload["loss"])
    except (RuntimeError, ValueError, KeyError) as err:
        raise CheckpointError(f"{what} ({str(err).strip().splitlines()[0]})") from err

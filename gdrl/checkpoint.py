"""Checkpoints written atomically (a temporary file renamed over the old one), read as data:
``torch.load(weights_only=True)``, which runs no code a file names."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict

__all__ = ["CheckpointError", "load_checkpoint", "load_loss_state", "save_checkpoint"]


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


def load_checkpoint(path: str | Path, *, key: str = "resume") -> dict[str, Any]:
    """The payload of a checkpoint file; ``key`` is the config key that named it, for errors."""
    path = Path(path).expanduser()
    if not path.is_file():
        raise CheckpointError(f"{key}: checkpoint {path} does not exist")
    try:
        with torch.serialization.safe_globals(_SAFE_GLOBALS):
            payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises several kinds for a corrupt or unsafe file
        reason = str(err).strip().splitlines()[-1] if str(err).strip() else type(err).__name__
        raise CheckpointError(f"{key}: cannot read checkpoint {path} ({reason[:200]})") from err
    if not isinstance(payload, dict) or "loss" not in payload:
        raise CheckpointError(f"{key}: {path} is not a gdrl checkpoint")
    return payload


def load_loss_state(loss: torch.nn.Module, payload: dict[str, Any], *, what: str) -> None:
    """Loads the Q-network and its target from ``payload``; ``what`` names the mismatch."""
    try:
        loss.load_state_dict(payload["loss"])
    except (RuntimeError, ValueError, KeyError) as err:
        raise CheckpointError(f"{what} ({str(err).splitlines()[0]})") from err

"""Checkpoints written atomically (a temporary file renamed over the old one)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

__all__ = ["CheckpointError", "load_checkpoint", "load_loss_state", "save_checkpoint"]


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable or does not fit the run."""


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
        payload = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # torch raises several kinds for a corrupt file
        raise CheckpointError(f"{key}: cannot read checkpoint {path} ({err})") from err
    if not isinstance(payload, dict) or "loss" not in payload:
        raise CheckpointError(f"{key}: {path} is not a gdrl checkpoint")
    return payload


def load_loss_state(loss: torch.nn.Module, payload: dict[str, Any], *, what: str) -> None:
    """Loads the Q-network and its target from ``payload``; ``what`` names the mismatch."""
    try:
        loss.load_state_dict(payload["loss"])
    except (RuntimeError, ValueError, KeyError) as err:
        raise CheckpointError(f"{what} ({str(err).splitlines()[0]})") from err

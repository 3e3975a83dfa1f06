"""Partial resets that cost what the reset worlds cost, on the CPU.

When some worlds of a batch end, TorchRL's ``step_and_maybe_reset`` calls ``_reset`` with a
``"_reset"`` mask, then merges its output into the data that goes on with ``TensorDict.where``
(``torchrl.envs.utils._update_during_reset``). ``torch.where`` reads and writes every element of
every key, at about 1 ns an element on these CPUs: for frames at B = 256, 5 MB of single frames
and their 4-frame stack in every step that resets a world, however few it resets.

:class:`RowMergedResets` merges by rows instead: each key's reset rows are copied into a copy of
the old tensor (``index_copy``, out of place as TorchRL's merge is), and the env's ``_reset``
observes only the reset worlds (:func:`observe_rows`); the other rows of its output keep the
worlds' last observation, so a transform that reads a partial reset's whole output (a running
normalisation, say) reads what the worlds see. Elsewhere (CUDA, where ``nonzero`` would be a
host sync and ``where`` is fast; nested batch dimensions or reset masks; data off the CPU)
TorchRL's merge runs unchanged. :class:`RowMergedTransformedEnv` is TorchRL's
``TransformedEnv`` with this merge: a ``TransformedEnv`` merges for the env it wraps.
"""

from __future__ import annotations

import dataclasses

import torch
from tensordict import TensorDictBase
from torch import Tensor
from torchrl.envs import TransformedEnv

__all__ = [
    "RowMergedResets", "RowMergedTransformedEnv", "merge_reset_rows", "observe_rows", "reset_rows",
    "row_mergeable",
]  # fmt: skip


def reset_rows(mask: Tensor | None) -> Tensor | None:
    """The indices of the worlds ``mask`` ``(B,)`` resets, on the CPU where it resets some but
    not all of them; None where every world is observed (no mask, all reset, or CUDA)."""
    if mask is None or mask.device.type != "cpu":
        return None
    rows = mask.reshape(-1).nonzero().squeeze(-1)
    return None if rows.numel() == mask.numel() else rows


def observe_rows(observe, percept, rows: Tensor | None, last: dict | None) -> dict[str, Tensor]:
    """``observe(percept)`` for the worlds ``rows`` only, the other rows from ``last`` (the
    worlds' last observation), in new tensors; every world observed where either is None."""
    if rows is None or last is None:
        return observe(percept)
    chosen = {f.name: _index(getattr(percept, f.name), rows) for f in dataclasses.fields(percept)}
    fresh = observe(dataclasses.replace(percept, **chosen))
    return {key: last[key].index_copy(0, rows, value) for key, value in fresh.items()}


def _index(value, rows):
    return None if value is None else value.index_select(0, rows)


def row_mergeable(tensordict: TensorDictBase, tensordict_reset: TensorDictBase, reset_keys) -> bool:
    """Whether :func:`merge_reset_rows` applies: one root ``"_reset"`` in ``tensordict`` with one
    flag a world, a 1-D batch, neither side on another device. (Each key must then have the same
    dtype and shape on both sides, as an env's specs make them.)"""
    if list(reset_keys) != ["_reset"] or tensordict.batch_dims != 1:
        return False
    reset = tensordict.get("_reset", None)
    return (
        reset is not None
        and reset.device.type == "cpu"
        and reset.numel() == tensordict.shape[0]
        and _on_cpu(tensordict.device)
        and _on_cpu(tensordict_reset.device)
    )


def merge_reset_rows(
    tensordict_reset: TensorDictBase, tensordict: TensorDictBase
) -> TensorDictBase:
    """TorchRL's merge of a partial reset (``_update_during_reset``: ``where`` with ``pad=0``) by
    rows, where :func:`row_mergeable`: ``tensordict`` with its ``"_reset"`` popped, each key's
    reset rows from ``tensordict_reset`` (zeros where a key is on one side only), in new
    tensors."""
    rows = tensordict.pop("_reset").reshape(-1).nonzero().squeeze(-1)
    fresh = tensordict_reset.exclude("_reset")
    if rows.numel() == tensordict.shape[0]:
        return tensordict.update(fresh)
    new, old = set(fresh.keys(True, True)), set(tensordict.keys(True, True))
    for key in new:
        value = fresh.get(key)
        kept = tensordict.get(key) if key in old else value.new_zeros(value.shape)
        tensordict.set(key, kept.index_copy(0, rows, value.index_select(0, rows)))
    for key in old - new:
        tensordict.set(key, tensordict.get(key).index_fill(0, rows, 0))
    return tensordict


class RowMergedResets:
    """Mixin for an ``EnvBase`` or a ``TransformedEnv``: partial resets merged by
    :func:`merge_reset_rows` where it applies, by TorchRL otherwise."""

    def _reset_proc_data(self, tensordict, tensordict_reset):
        if tensordict is None or not row_mergeable(tensordict, tensordict_reset, self.reset_keys):
            return super()._reset_proc_data(tensordict, tensordict_reset)
        # what TorchRL's own _reset_proc_data does before its merge (a TransformedEnv's
        # _complete_done does nothing)
        self._complete_done(self.full_done_spec, tensordict_reset)
        self._reset_check_done(tensordict, tensordict_reset)
        return merge_reset_rows(tensordict_reset, tensordict)


class RowMergedTransformedEnv(RowMergedResets, TransformedEnv):
    """TorchRL's ``TransformedEnv`` with its partial resets merged by rows (:class:`RowMergedResets`)."""


def _on_cpu(device) -> bool:
    """A tensordict's device is on the CPU, or None (its leaves', which index_copy serves too)."""
    return device is None or torch.device(device).type == "cpu"

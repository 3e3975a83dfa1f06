"""Partial resets that cost what the reset worlds cost, on the CPU.

When some worlds of a batch end, TorchRL's ``step_and_maybe_reset`` calls ``_reset`` with a
``"_reset"`` mask, then merges its output into the data that goes on with ``TensorDict.where``
(``torchrl.envs.utils._update_during_reset``). ``torch.where`` reads and writes every element of
every key: about 1 ns an element on these CPUs, 7 ms a step for the frame stack of 256 worlds
(4 MB of pixels and their 4-frame stack), when a step resets a few of them.

:class:`RowMergedResets` merges by rows instead: each key's reset rows are copied into a copy of
the old tensor (``index_copy``, out of place as TorchRL's merge is), and ``_reset`` observes only
the reset rows (:func:`observe_rows`). The rows of a partial reset's output outside the mask are
never read: TorchRL's merge takes them from the data that goes on, and ``CatFrames`` stacks only
the reset rows. Elsewhere (CUDA, where ``nonzero`` would be a host sync and ``where`` is fast;
nested batch dimensions; keys on one side only) TorchRL's merge runs unchanged.
"""

from __future__ import annotations

import dataclasses

from tensordict import TensorDictBase
from torch import Tensor

__all__ = [
    "RowMergedResets", "merge_reset_rows", "observe_rows", "reset_rows", "row_mergeable",
]  # fmt: skip


def reset_rows(mask: Tensor | None) -> Tensor | None:
    """The indices of the worlds ``mask`` ``(B,)`` resets, on the CPU where it resets some but
    not all of them; None where every world is observed (no mask, all reset, or CUDA)."""
    if mask is None or mask.device.type != "cpu":
        return None
    rows = mask.reshape(-1).nonzero().squeeze(-1)
    return None if rows.numel() == mask.numel() else rows


def observe_rows(observe, percept, rows: Tensor | None) -> dict[str, Tensor]:
    """``observe(percept)`` for the worlds ``rows`` only (all where None), as ``(B, ...)``
    tensors with zeros in the other rows (which a partial reset's merge never reads)."""
    if rows is None:
        return observe(percept)
    fields = dataclasses.fields(percept)
    chosen = {f.name: _index(getattr(percept, f.name), rows) for f in fields}
    batch = percept.lidar_ranges.shape[0]
    out = {}
    for key, value in observe(dataclasses.replace(percept, **chosen)).items():
        full = value.new_zeros((batch, *value.shape[1:]))
        out[key] = full.index_copy_(0, rows, value)
    return out


def _index(value, rows):
    return None if value is None else value.index_select(0, rows)


def row_mergeable(tensordict: TensorDictBase, reset_keys) -> bool:
    """Whether :func:`merge_reset_rows` applies: one root ``"_reset"`` in ``tensordict``, on the
    CPU, with a 1-D batch."""
    if list(reset_keys) != ["_reset"] or tensordict.batch_dims != 1:
        return False
    reset = tensordict.get("_reset", None)
    return reset is not None and reset.device.type == "cpu"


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
        if tensordict is None or not row_mergeable(tensordict, self.reset_keys):
            return super()._reset_proc_data(tensordict, tensordict_reset)
        # what TorchRL's own _reset_proc_data does before its merge (a TransformedEnv's
        # _complete_done does nothing)
        self._complete_done(self.full_done_spec, tensordict_reset)
        self._reset_check_done(tensordict, tensordict_reset)
        return merge_reset_rows(tensordict_reset, tensordict)

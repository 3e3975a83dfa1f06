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
normalisation, say) reads what the worlds see. An env whose ``_reset`` output is whole (its
other rows hold the values of the tensors its last step handed out, unedited:
:class:`StepContinuingResets`) is not merged at all. Elsewhere (CUDA, where ``nonzero`` would be
a host sync and ``where`` is fast; nested batch dimensions or reset masks; data off the CPU)
TorchRL's merge runs unchanged. :class:`RowMergedTransformedEnv` is TorchRL's
``TransformedEnv`` with this merge: a ``TransformedEnv`` merges for the env it wraps.
"""

from __future__ import annotations

import dataclasses

import torch
from tensordict import TensorDict, TensorDictBase
from torch import Tensor
from torchrl.envs import CatFrames, Compose, TransformedEnv

__all__ = [
    "RowCatFrames", "RowMergedResets", "RowMergedTransformedEnv", "StepContinuingResets",
    "carry_rows", "continues_step",
    "merge_reset_rows", "observe_rows", "reset_rows", "row_mergeable",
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


def carry_rows(last: dict, rows: Tensor) -> dict:
    """``last``'s tensors (a nested dict) with the rows ``rows`` zeroed, in new tensors: a
    partial reset's step results (done flags, collisions, reward terms) that keep the last
    step's values in the worlds that go on."""
    return {
        key: carry_rows(value, rows) if isinstance(value, dict) else value.index_fill(0, rows, 0)
        for key, value in last.items()
    }


def continues_step(tensordict: TensorDictBase, tensordict_reset: TensorDictBase, basis) -> bool:
    """Whether a partial reset built on ``basis`` = ``(its "_reset" mask, {key: (tensor,
    version)} of what the env's last step handed out)`` is whole for ``tensordict``:
    ``tensordict`` resets with that very mask and holds that step's very tensors, unedited (the
    same in-place version counter), under every key of ``tensordict_reset``. The env vouches
    that the reset's other rows are those tensors' values."""
    if basis is None or tensordict.get("_reset", None) is not basis[0]:
        return False
    handed = basis[1]
    keys = [key for key in tensordict_reset.keys(True, True) if key != "_reset"]
    if any(key not in handed for key in keys):
        return False
    held = {key: value for key, value in tensordict.items(True, True) if key in handed}
    return all(
        held.get(key) is handed[key][0] and held[key]._version == handed[key][1] for key in keys
    )


def _flat(nested: dict, prefix: tuple = ()) -> dict:
    """``{key, or nested key tuple: tensor}`` of a nested dict, as ``keys(True, True)`` names
    them."""
    out = {}
    for key, value in nested.items():
        name = (*prefix, key)
        if isinstance(value, dict):
            out.update(_flat(value, name))
        else:
            out[name if len(name) > 1 else key] = value
    return out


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
    tensordict_reset: TensorDictBase, tensordict: TensorDictBase, *, whole: bool = False
) -> TensorDictBase:
    """TorchRL's merge of a partial reset (``_update_during_reset``: ``where`` with ``pad=0``) by
    rows, where :func:`row_mergeable`: ``tensordict`` with its ``"_reset"`` popped, each key's
    reset rows from ``tensordict_reset`` (zeros where a key is on one side only), in new
    tensors. ``whole``: ``tensordict_reset``'s other rows already equal ``tensordict``'s, so its
    tensors are taken as they are."""
    rows = tensordict.pop("_reset").reshape(-1).nonzero().squeeze(-1)
    fresh = tensordict_reset.exclude("_reset")
    if rows.numel() == tensordict.shape[0]:
        _take(tensordict, fresh)
        return tensordict
    new = set(fresh.keys(True, True))
    # TorchRL's zeros in the reset rows of the keys only the old data has
    only = [key for key in tensordict.keys(True, True) if key not in new]
    zeroed = {key: tensordict.get(key).index_fill(0, rows, 0) for key in only}
    if whole:
        _take(tensordict, fresh)
    else:
        for key in new:
            value = fresh.get(key)
            kept = tensordict.get(key, None)
            kept = value.new_zeros(value.shape) if kept is None else kept
            tensordict.set(key, kept.index_copy(0, rows, value.index_select(0, rows)))
    for key, value in zeroed.items():
        tensordict.set(key, value)
    return tensordict


def _take(tensordict: TensorDictBase, fresh: TensorDictBase) -> None:
    """``tensordict.update(fresh)`` without re-checking values that passed the env's specs:
    TorchRL's ``step_mdp`` sets its keys so too (``_set_str(..., validated=True)``)."""
    for key, value in fresh.items():
        if isinstance(value, TensorDictBase) and key in tensordict.keys():
            _take(tensordict.get(key), value)
        else:
            tensordict._set_str(key, value, validated=True, inplace=False)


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
        whole = self._continues_step(tensordict, tensordict_reset)
        return merge_reset_rows(tensordict_reset, tensordict, whole=whole)

    def _continues_step(self, tensordict, tensordict_reset) -> bool:
        """Whether ``tensordict_reset``'s rows that ``tensordict`` does not reset already hold
        ``tensordict``'s values, so no merge is needed. An env says so where it knows: this
        default does not."""
        return False


class StepContinuingResets(RowMergedResets):
    """Mixin for an ``EnvBase`` whose partial resets are whole: an env whose ``_reset`` observes
    only the reset worlds (:func:`observe_rows`) and computes its ground truth from its state,
    so that the other rows hold its last step's values. It ends ``_step`` with
    :meth:`_step_output` and ``_reset`` with :meth:`_reset_output`, names the keys of its step
    results (done flags, reward terms...) in ``STEP_RESULTS`` and makes a full reset's in
    ``_step_results_at_reset``. A partial reset right after a step carries that step's results
    in the worlds that go on (:func:`carry_rows`) and is then not merged at all, where the data
    holds what the step handed out, unedited (:func:`continues_step`)."""

    STEP_RESULTS = ("done", "terminated", "truncated")  # an env adds its own
    _last_step = None  # (the nested dict of tensors the last step handed out, their versions)
    _reset_basis = None  # (the "_reset" mask, those versions) the last partial reset built on

    def _step_output(self, out: dict) -> TensorDictBase:
        """``out`` (nested dicts of ``(B, ...)`` tensors the env made on its device) as the
        step's TensorDict, kept, with each tensor's in-place version, as the basis of a whole
        partial reset. It skips TensorDict's per-value checks, as TorchRL's own env wrappers do
        (``gym_like``, ``brax``): ninety of its hundred microseconds at B = 1024; a full reset
        checks the same keys."""
        self._last_step = (out, {k: (v, v._version) for k, v in _flat(out).items()})
        return TensorDict._new_unsafe(out, batch_size=self.batch_size, device=self.device)

    def _reset_output(self, out: dict, rows: Tensor | None, reset: Tensor | None):
        """The reset's TensorDict: its observation and ground truth ``out``, and the step
        results, zero where ``rows`` (the reset worlds of a partial reset, or None) and
        carried from the last step elsewhere, if no reset came since. A full reset checks every
        value's batch size and device, so a custom observation kind's wrong shape is caught
        there."""
        last, self._last_step, self._reset_basis = self._last_step, None, None
        if rows is None or last is None:
            out.update(self._step_results_at_reset())
            return TensorDict(out, batch_size=self.batch_size, device=self.device)
        out.update(carry_rows({name: last[0][name] for name in self.STEP_RESULTS}, rows))
        self._reset_basis = (reset, last[1])
        return TensorDict._new_unsafe(out, batch_size=self.batch_size, device=self.device)

    def _continues_step(self, tensordict, tensordict_reset) -> bool:
        basis, self._reset_basis = self._reset_basis, None
        return continues_step(tensordict, tensordict_reset, basis)


class RowMergedTransformedEnv(RowMergedResets, TransformedEnv):
    """TorchRL's ``TransformedEnv`` with its partial resets merged by rows (:class:`RowMergedResets`),
    and not merged at all where the env's reset output is whole and every transform's is (each
    has a ``_continues_step`` that names the keys it vouches for, as :class:`RowCatFrames`)."""

    def _continues_step(self, tensordict, tensordict_reset) -> bool:
        transforms = self.transform if isinstance(self.transform, Compose) else [self.transform]
        vouched = set()
        for transform in transforms:
            check = getattr(transform, "_continues_step", None)
            keys = None if check is None else check(tensordict)
            if keys is None:
                return False
            vouched.update(keys)
        check = getattr(self.base_env, "_continues_step", None)
        return check is not None and check(tensordict, tensordict_reset.exclude(*vouched))


class RowCatFrames(CatFrames):
    """TorchRL's ``CatFrames`` (its options, its offline stacking for replay buffers) with the
    online stack built by rows, where ``padding="same"`` (the default):

    * a step appends the new frame in one ``cat``: ``CatFrames`` rolls its buffer, copies the
      frame in and clones the buffer, three passes over every stack;
    * a partial reset on the CPU restarts the reset worlds' stacks alone (``index_copy``;
      ``CatFrames`` indexes with the mask, reads and writes the stacks back, clones the buffer);
      its other rows are the stacks the last step handed out, so
      :class:`RowMergedTransformedEnv` takes it whole.

    The stacks are the same as ``CatFrames``'s; the buffer is a copy of what goes out, so a
    consumer that edits an output in place does not change the next stack. Elsewhere (constant
    padding, nested reset masks, CUDA resets) ``CatFrames`` runs."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._handed_out = {}  # out key -> the stack the last call returned
        self._reset_basis = None  # (mask, stacks handed out) a whole reset was built on

    def _call(self, next_tensordict: TensorDictBase, _reset=None) -> TensorDictBase:
        online = not (self.as_inverse or self.future or self.mask_key is not None)
        by_rows = _reset is None or (_reset.ndim == 1 and _reset.device.type == "cpu")
        if self.padding != "same" or not online or not by_rows:
            self._handed_out, self._reset_basis = {}, None
            return super()._call(next_tensordict, _reset=_reset)
        rows = None if _reset is None else _reset.nonzero().squeeze(-1)
        last, self._handed_out = self._handed_out, {}
        basis = {}
        for in_key, out_key in zip(self.in_keys, self.out_keys, strict=True):
            name = f"_cat_buffers_{in_key}"
            data = next_tensordict.get(in_key)
            buffer = getattr(self, name)
            if isinstance(buffer, torch.nn.parameter.UninitializedBuffer):
                buffer = self._make_missing_buffer(data, name)
            stack, out = self._stack(buffer, data, rows, last.get(out_key))
            if rows is not None and out_key in last and rows.numel() < data.shape[0]:
                basis[out_key] = last[out_key]
            setattr(self, name, stack)
            self._handed_out[out_key] = out
            next_tensordict.set(out_key, out)
        self._reset_basis = (_reset, basis) if basis else None
        return next_tensordict

    def _stack(self, buffer: Tensor, data: Tensor, rows: Tensor | None, handed_out):
        """``(the new buffer, the stack handed out)`` after a step (``rows`` None) or a reset of
        the worlds ``rows``."""
        if rows is None:  # a step: drop the oldest frame, append the new one
            d = data.size(self.dim)
            stack = torch.cat(
                (buffer.narrow(self.dim, d, buffer.size(self.dim) - d), data), self.dim
            )
            return stack, stack.clone()
        repeats = [1] * data.ndim
        repeats[self.dim] = self.N
        fresh = data.index_select(0, rows).repeat(repeats)  # "same": the first frame N times
        if rows.numel() == data.shape[0]:
            return fresh, fresh.clone()
        buffer.index_copy_(0, rows, fresh)  # in place: the buffer never goes out
        # the other rows as the last call handed them out, as TorchRL's merge keeps them
        kept = handed_out if handed_out is not None else buffer
        return buffer, kept.index_copy(0, rows, fresh)

    def _continues_step(self, tensordict) -> set | None:
        """The out keys of a reset whose other rows are the stacks the last step handed out,
        ``tensordict``'s (see :class:`RowMergedTransformedEnv`); None if it was not such a reset."""
        basis, self._reset_basis = self._reset_basis, None
        reset = tensordict.get("_reset", None)
        if basis is None or reset is None or not torch.equal(reset.reshape(-1), basis[0]):
            return None
        stacks = basis[1]
        if any(tensordict.get(key, None) is not stack for key, stack in stacks.items()):
            return None
        return set(stacks) if set(stacks) == set(self.out_keys) else None


def _on_cpu(device) -> bool:
    """A tensordict's device is on the CPU, or None (its leaves', which index_copy serves too)."""
    return device is None or torch.device(device).type == "cpu"

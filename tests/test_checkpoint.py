"""Checkpoints are data: read with ``weights_only``, a file that names code is refused."""

from __future__ import annotations

import pytest
import torch

from gdrl.checkpoint import CheckpointError, load_checkpoint


class _Planted:
    """An object whose unpickling would run code: it creates the file ``marker``."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def test_a_checkpoint_is_data_and_one_that_names_code_is_refused(tmp_path):
    """A checkpoint is read with ``weights_only``: one that would run code on loading is refused
    in one line naming it, and the code does not run; a TensorDict (the replay buffer's) loads,
    and its rebuild builds no other class."""
    from tensordict import TensorDict

    from gdrl.checkpoint import _tensordict_from_state

    marker = tmp_path / "ran"
    bad = tmp_path / "bad.pt"
    torch.save({"loss": {}, "config": _Planted(marker)}, bad)
    with pytest.raises(CheckpointError, match=f"resume: cannot read checkpoint {bad}") as err:
        load_checkpoint(bad)
    assert "\n" not in str(err.value) and not marker.exists()
    good = tmp_path / "good.pt"
    buffer = TensorDict({"obs": torch.arange(6.0).view(3, 2)}, batch_size=[3])
    torch.save({"loss": {"w": torch.ones(2)}, "buffer": {"storage": buffer}}, good)
    loaded = load_checkpoint(good)["buffer"]["storage"]
    assert isinstance(loaded, TensorDict) and torch.equal(loaded["obs"], buffer["obs"])
    with pytest.raises(TypeError, match="TensorDicts, not"):
        _tensordict_from_state(dict, {})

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
    state = {"frames": 4, "updates": 1, "history": {"frames": [4]}}
    torch.save(_payload(buffer={"storage": buffer}, state=state, **RESUMABLE), good)
    loaded = load_checkpoint(good)["buffer"]["storage"]
    assert isinstance(loaded, TensorDict) and torch.equal(loaded["obs"], buffer["obs"])
    with pytest.raises(TypeError, match="TensorDicts, not"):
        _tensordict_from_state(dict, {})


RESUMABLE = {"optimizer": {"state": {}}, "egreedy": {"eps": torch.tensor(0.1)}}


def _payload(**parts):
    base = {"config": {"env": {"scenario": "random"}}, "loss": {"w": torch.ones(2)}}
    base.update(parts)
    return {k: v for k, v in base.items() if v is not None}


@pytest.mark.parametrize(
    "content, reason",
    [
        ([1, 2], "it holds a list, not a dict"),
        (_payload(config=None), "'config' is missing"),
        (_payload(loss=None), "'loss' is missing"),
        (_payload(config=[1]), "'config' is not a mapping"),
        (_payload(config={"seed": 0}), "its 'config' has no 'env' node"),
        (_payload(loss={"w": [1.0]}), r"'loss' entries \['w'\] are not tensors"),
        (_payload(loss={}), "'loss' is empty"),
    ],
)
def test_each_malformed_checkpoint_has_its_line(tmp_path, content, reason):
    """A file torch reads as data but that is no gdrl checkpoint: one line, naming the file
    and the part that is wrong."""
    path = tmp_path / "odd.pt"
    torch.save(content, path)
    with pytest.raises(CheckpointError) as err:
        load_checkpoint(path, key="checkpoint")
    assert (
        str(err.value)
        == f"checkpoint: {path} is not a gdrl checkpoint: {reason.replace(chr(92), '')}"
    )


def test_a_resumed_checkpoint_needs_its_counters(tmp_path):
    path = tmp_path / "run.pt"
    torch.save(_payload(), path)
    with pytest.raises(CheckpointError, match="'state' is missing"):
        load_checkpoint(path)  # key resume: a resumed run needs the counters
    assert load_checkpoint(path, key="checkpoint")["loss"]["w"].sum() == 2  # an evaluation does not
    counters = {"frames": 5, "updates": 0, "history": {}}
    torch.save(_payload(state=counters), path)
    with pytest.raises(CheckpointError, match="'optimizer' is missing"):
        load_checkpoint(path)
    torch.save(_payload(state={**counters, "frames": -1}, **RESUMABLE), path)
    with pytest.raises(CheckpointError, match="non-negative integer 'frames' and 'updates'"):
        load_checkpoint(path)
    for history in (None, {"rewards": []}):
        torch.save(_payload(state={**counters, "history": history}, **RESUMABLE), path)
        with pytest.raises(CheckpointError, match="no 'history' mapping of"):
            load_checkpoint(path)
    torch.save(_payload(state={**counters, "history": {"loss": 3}}, **RESUMABLE), path)
    with pytest.raises(CheckpointError, match="entries are not lists"):
        load_checkpoint(path)
    torch.save(_payload(state=counters, **RESUMABLE), path)
    assert load_checkpoint(path)["state"]["frames"] == 5


@pytest.mark.filterwarnings("ignore:.*holds pickled objects")
@pytest.mark.parametrize("content", [b"", b"not a checkpoint at all", b"PK\x03\x04broken"])
def test_a_corrupt_file_is_one_line_naming_it(tmp_path, content):
    path = tmp_path / "corrupt.pt"
    path.write_bytes(content)
    for trust in (False, True):
        with pytest.raises(CheckpointError, match=f"cannot read checkpoint {path} as data") as err:
            load_checkpoint(path, trust=trust)
        assert "\n" not in str(err.value)


def test_trusting_an_older_checkpoint_is_an_explicit_opt_in_that_runs_no_code(tmp_path):
    """An older checkpoint holding OmegaConf and numpy containers is refused, the refusal says
    how to opt in, and with ``trust`` it loads with a warning; a file that names a function to
    call is refused even with ``trust``, and nothing runs."""
    import numpy as np
    from omegaconf import DictConfig, OmegaConf

    old = tmp_path / "old.pt"
    config = OmegaConf.create({"env": {"scenario": "random"}, "seeds": [0, 1]})
    torch.save(_payload(config=config, score=np.float64(0.5), steps=np.arange(3)), old)
    with pytest.raises(CheckpointError, match="trust_checkpoint=true also rebuilds"):
        load_checkpoint(old, key="checkpoint")
    with pytest.warns(UserWarning, match="is an older checkpoint"):
        payload = load_checkpoint(old, key="checkpoint", trust=True)
    assert isinstance(payload["config"], DictConfig) and payload["config"].env.scenario == "random"
    assert payload["score"] == 0.5 and list(payload["steps"]) == [0, 1, 2]
    marker = tmp_path / "ran"
    hostile = tmp_path / "hostile.pt"
    torch.save(_payload(config=config, extra=_Planted(marker)), hostile)
    with pytest.raises(CheckpointError, match=r"names \['io.open'\].*even with trust") as err:
        load_checkpoint(hostile, key="checkpoint", trust=True)
    assert not marker.exists() and "\n" not in str(err.value)

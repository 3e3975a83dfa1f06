"""Partial resets merged by rows: the same data as TorchRL's ``where`` merge, for the merge alone
and for whole rollouts of the env and of its frame stack."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import EnvBase, RewardSum, TransformedEnv
from torchrl.envs.utils import _update_during_reset

import gdrl
from gdrl.envs.factory import frame_stacker
from gdrl.envs.resets import (
    RowMergedTransformedEnv,
    merge_reset_rows,
    observe_rows,
    reset_rows,
    row_mergeable,
)  # fmt: skip


def _data(batch: int, generator: torch.Generator, *, extra: str) -> TensorDict:
    """Random leaves of several dtypes and shapes, one nested, one key only on this side."""
    return TensorDict(
        {
            "pixels": torch.randint(
                0, 255, (batch, 2, 3, 3), dtype=torch.uint8, generator=generator
            ),
            "pose": torch.randn(batch, 3, generator=generator),
            "index": torch.randint(0, 9, (batch, 1), generator=generator),
            "collision": {
                "robot": torch.rand(batch, 1, generator=generator) < 0.5,
                extra: torch.randn(batch, 1, generator=generator),  # nested, this side only
            },
            extra: torch.randn(batch, 2, generator=generator),
        },
        batch_size=[batch],
    )


@pytest.mark.parametrize("pattern", ["some", "none", "all", "one"])
def test_merge_by_rows_equals_torchrl_where(pattern):
    g = torch.Generator().manual_seed(3)
    batch = 7
    reset = {
        "some": torch.tensor([1, 0, 0, 1, 1, 0, 1], dtype=torch.bool),
        "none": torch.zeros(batch, dtype=torch.bool),
        "all": torch.ones(batch, dtype=torch.bool),
        "one": torch.tensor([0, 0, 0, 0, 0, 0, 1], dtype=torch.bool),
    }[pattern].unsqueeze(-1)
    current = _data(batch, g, extra="action").set("_reset", reset)
    fresh = _data(batch, g, extra="reset_only")
    expected = _update_during_reset(fresh.clone(), current.clone(), ["_reset"])
    assert row_mergeable(current, fresh, ["_reset"])
    merged = merge_reset_rows(fresh, current)
    assert "_reset" not in merged.keys()
    assert set(merged.keys(True, True)) == set(expected.keys(True, True))
    for key in expected.keys(True, True):
        assert torch.equal(merged.get(key), expected.get(key)), key


def test_merge_leaves_the_data_the_step_handed_out_unchanged():
    g = torch.Generator().manual_seed(0)
    current = _data(5, g, extra="action")
    handed_out = {k: v for k, v in current.items(True, True)}  # the same tensor objects
    copies = {k: v.clone() for k, v in handed_out.items()}
    current.set("_reset", torch.tensor([[1], [0], [1], [0], [0]], dtype=torch.bool))
    merge_reset_rows(_data(5, g, extra="action"), current)
    for key, value in handed_out.items():
        assert torch.equal(value, copies[key]), key


def test_the_row_merge_applies_only_to_one_flat_reset_on_the_cpu():
    td = TensorDict({"x": torch.zeros(4, 1), "_reset": torch.ones(4, 1, dtype=torch.bool)}, [4])
    fresh = td.exclude("_reset")
    assert row_mergeable(td, fresh, ["_reset"])
    assert not row_mergeable(td, fresh, [("agents", "_reset")])
    assert not row_mergeable(td.exclude("_reset"), fresh, ["_reset"])
    wide = td.clone().set("_reset", torch.ones(4, 2, dtype=torch.bool))  # two flags a world
    assert not row_mergeable(wide, fresh, ["_reset"])
    assert not row_mergeable(td, fresh.to("meta"), ["_reset"])  # data off the CPU
    assert not row_mergeable(td.to("meta"), fresh, ["_reset"])
    nested = TensorDict(
        {"x": torch.zeros(2, 3, 1), "_reset": torch.ones(2, 3, 1, dtype=torch.bool)}, [2, 3]
    )
    assert not row_mergeable(nested, nested.exclude("_reset"), ["_reset"])


def test_reset_rows_and_observe_rows():
    assert reset_rows(None) is None
    assert reset_rows(torch.ones(4, dtype=torch.bool)) is None  # all: observe every world
    assert reset_rows(torch.ones(4, dtype=torch.bool, device="meta")) is None
    assert torch.equal(reset_rows(torch.tensor([False, True, False, True])), torch.tensor([1, 3]))
    assert reset_rows(torch.zeros(3, dtype=torch.bool)).numel() == 0

    @dataclass
    class P:  # a percept: a dataclass of (B, ...) tensors or None
        lidar_ranges: torch.Tensor
        extra: torch.Tensor | None = None

    percept = P(torch.arange(12.0).view(4, 3))
    last = {"obs": -torch.ones(4, 3)}
    out = observe_rows(lambda p: {"obs": p.lidar_ranges * 2}, percept, torch.tensor([1, 3]), last)
    assert torch.equal(out["obs"][[1, 3]], percept.lidar_ranges[[1, 3]] * 2)
    assert torch.equal(out["obs"][[0, 2]], -torch.ones(2, 3))  # the last observation, kept
    assert torch.equal(last["obs"], -torch.ones(4, 3))  # out of place
    full = observe_rows(lambda p: {"obs": p.lidar_ranges * 2}, percept, None, last)
    assert torch.equal(full["obs"], percept.lidar_ranges * 2)


def test_a_reset_of_no_world_changes_nothing():
    env = gdrl.GuideDogEnv(batch_size=[3], pool_size=6, seed=2)
    td = env.reset()
    td["action"] = torch.ones(3, dtype=torch.long)
    _, td = env.step_and_maybe_reset(td)
    before, state = td.clone(), env._state.clone()
    out = env.reset(td.set("_reset", torch.zeros(3, 1, dtype=torch.bool)))
    assert torch.equal(env._state, state)
    for key in ("observation", "robot_pose", "lidar_ranges", "episode_index"):
        assert torch.equal(out[key], before[key]), key
    # what a transform above the env reads of a partial reset: the kept worlds' observation
    raw = env._reset(TensorDict({"_reset": torch.tensor([[True], [False], [False]])}, [3]))
    assert torch.equal(raw["observation"][1:], before["observation"][1:])
    assert not torch.equal(raw["observation"][0], before["observation"][0])  # world 0 restarted


class _TorchRLMergedEnv(gdrl.GuideDogEnv):
    """The reference: every world observed at every reset, and TorchRL's own merge."""

    _reset_proc_data = EnvBase._reset_proc_data

    def _observe(self, rows=None):
        return super()._observe(None)


def _rollout(env, steps: int, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    td = env.reset()
    out = []
    for step in range(steps):
        if step in (1, 2):  # staggers the worlds' time limits: later resets are partial
            stagger = torch.arange(env.batch_size[0]) % 3 == step
            td = env.reset(td.set("_reset", stagger.unsqueeze(-1)))
        td["action"] = torch.randint(env.action_spec.n, env.batch_size, generator=g)
        data, td = env.step_and_maybe_reset(td)
        out.append((data.clone(), td.clone()))
    return out


@pytest.mark.parametrize(
    ("observation", "pedestrians", "transform"),
    [
        ("vector", 0, None),
        ("vector", 0, RewardSum),  # the training env: the merge of a TransformedEnv
        ("vector_pedestrians", 3, None),
        ("frames", 0, None),
        ("frames", 3, None),
    ],
)
def test_rollouts_equal_with_torchrl_merge(observation, pedestrians, transform):
    # short episodes and random actions: many partial resets, at different steps per world
    kwargs = dict(batch_size=[6], observation=observation, pool_size=6, max_steps=5, seed=11)
    if pedestrians:
        kwargs["pedestrians"] = {"count": pedestrians}
    ours, ref = gdrl.GuideDogEnv(**kwargs), _TorchRLMergedEnv(**kwargs)
    if observation == "frames":
        ours = RowMergedTransformedEnv(ours, frame_stacker(3))
        ref = TransformedEnv(ref, frame_stacker(3))
    if transform is not None:
        ours, ref = RowMergedTransformedEnv(ours, transform()), TransformedEnv(ref, transform())
    else:
        assert isinstance(gdrl.make_env(**kwargs), type(ours))
    partial = 0
    for (a, a_next), (b, b_next) in zip(_rollout(ours, 24), _rollout(ref, 24), strict=True):
        done = a["next", "done"]
        partial += int(done.any() and not done.all())
        for x, y in ((a, b), (a_next, b_next)):
            assert set(x.keys(True, True)) == set(y.keys(True, True))
            for key in x.keys(True, True):
                assert torch.equal(x.get(key), y.get(key)), key
    assert partial >= 6  # steps that reset some worlds but not all

"""Partial resets merged by rows: the same data as TorchRL's ``where`` merge, for the merge alone
and for whole rollouts of the env and of its frame stack."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import CatFrames, EnvBase, RewardSum, TransformedEnv
from torchrl.envs.utils import _update_during_reset

import gdrl
from gdrl.envs.factory import STACKED_PIXELS, frame_stacker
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
    """The reference: every world observed at every reset, every view of the state computed
    where it is read, and TorchRL's own merge."""

    _reset_proc_data = EnvBase._reset_proc_data

    def _observe(self, rows=None):
        return super()._observe(None)

    def _of_state(self, name, inputs, compute):  # no memo of the state's views
        return compute()


def _torchrl_frame_stack(n: int) -> CatFrames:
    return CatFrames(N=n, dim=-3, in_keys=["pixels"], out_keys=[STACKED_PIXELS])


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
        ref = TransformedEnv(ref, _torchrl_frame_stack(3))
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


def _count_merges(monkeypatch) -> list[bool]:
    """Each row merge's ``whole``, in order."""
    import gdrl.envs.resets as resets

    merges = []
    merge = resets.merge_reset_rows
    monkeypatch.setattr(
        resets, "merge_reset_rows", lambda a, b, whole=False: merges.append(whole) or merge(a, b, whole=whole)
    )  # fmt: skip
    return merges


def test_a_partial_reset_right_after_a_step_is_taken_whole(monkeypatch):
    """Its other rows are that step's values, so the merge copies nothing; data that does not
    hold the last step's tensors (a clone) is merged by rows. Both as TorchRL merges."""
    merges = _count_merges(monkeypatch)
    kwargs = dict(batch_size=[16], pool_size=8, max_steps=12, seed=3)
    env, ref = gdrl.GuideDogEnv(**kwargs), _TorchRLMergedEnv(**kwargs)
    g = torch.Generator().manual_seed(1)
    td, td_ref = env.reset(), ref.reset()
    for step in range(60):
        action = torch.randint(env.action_spec.n, env.batch_size, generator=g)
        td["action"], td_ref["action"] = action, action.clone()
        if step % 7 in (1, 3):  # a user's edit of the step's data: TorchRL keeps it
            mask = (torch.arange(16) % 5 == step % 5).unsqueeze(-1)
            for data in (td, td_ref):  # a tensor replaced, or one edited in place
                if step % 7 == 1:
                    data.set("speed", data["speed"] + 1)
                else:
                    data["turn_rate"].add_(1)
                data.set("_reset", mask.clone())
            td, td_ref = env.reset(td), ref.reset(td_ref)
            assert merges[-1] is False
        if step % 7 == 5:  # a second partial reset, with no step since: merged
            mask = (torch.arange(16) % 3 == 0).unsqueeze(-1)
            for e, data in ((env, td), (ref, td_ref)):
                e.reset(data.clone(False).set("_reset", ~mask))
            td, td_ref = env.reset(td.set("_reset", mask)), ref.reset(td_ref.set("_reset", mask))
            assert merges[-1] is False
        _, td = env.step_and_maybe_reset(td)
        _, td_ref = ref.step_and_maybe_reset(td_ref)
        assert set(td.keys(True, True)) == set(td_ref.keys(True, True))
        for key in td.keys(True, True):
            assert torch.equal(td.get(key), td_ref.get(key)), key
    assert merges.count(True) >= 6, str(merges)


def test_the_frame_stack_of_a_partial_reset_is_taken_whole(monkeypatch):
    merges = _count_merges(monkeypatch)
    kwargs = dict(batch_size=[8], observation="frames", pool_size=8, max_steps=6, seed=4)
    env = gdrl.make_env(**kwargs)
    ref = TransformedEnv(_TorchRLMergedEnv(**kwargs), _torchrl_frame_stack(4))
    for (a, a_next), (b, b_next) in zip(_rollout(env, 20), _rollout(ref, 20), strict=True):
        for x, y in ((a, b), (a_next, b_next)):
            for key in y.keys(True, True):
                assert torch.equal(x.get(key), y.get(key)), key
    assert merges.count(True) >= 4 and False not in merges
    # the last step's stacks edited in place (taken whole), or replaced (merged by rows)
    for replace in (False, True):
        live = []
        for e in (env, ref):
            td = e.reset()
            for _ in range(3):
                _, td = e.step_and_maybe_reset(td.set("action", torch.ones(8, dtype=torch.long)))
            stack = td[STACKED_PIXELS]
            td.set(STACKED_PIXELS, stack // 2) if replace else stack.floor_divide_(2)
            live.append(e.reset(td.set("_reset", torch.arange(8).unsqueeze(-1) % 2 == 1)))
        assert merges[-1] is not replace
        for key in live[1].keys(True, True):
            assert torch.equal(live[0].get(key), live[1].get(key)), key


@pytest.mark.parametrize("n", [1, 3])
def test_row_cat_frames_stacks_as_cat_frames_does(n):
    """Steps, full and partial resets, an output edited in place by its consumer: the same
    stacks and the same buffer, on plain data (no env)."""
    from gdrl.envs.resets import RowCatFrames

    g = torch.Generator().manual_seed(n)
    ours, ref = (
        cls(N=n, dim=-3, in_keys=["pixels"], out_keys=["stack"], reset_key="_reset")
        for cls in (RowCatFrames, CatFrames)
    )  # fmt: skip
    masks = [None, None, [1, 0, 0, 1, 0], None, [0, 0, 0, 0, 1], [1, 1, 1, 1, 1], None]
    for step, mask in enumerate([[1] * 5, *masks]):
        frame = torch.randint(0, 255, (5, 2, 3, 3), dtype=torch.uint8, generator=g)
        outs = []
        for t in (ours, ref):
            data = TensorDict({"pixels": frame.clone()}, [5])
            if mask is None:
                outs.append(t._call(data)["stack"])
            else:
                reset = torch.tensor(mask, dtype=torch.bool).unsqueeze(-1)
                outs.append(t._reset(TensorDict({"_reset": reset}, [5]), data)["stack"])
        assert torch.equal(outs[0], outs[1]), step
        assert torch.equal(ours._cat_buffers_pixels, ref._cat_buffers_pixels), step
        if step == 1:  # a step's output edited by its consumer: the next step's stack is not
            outs[0].zero_(), outs[1].zero_()

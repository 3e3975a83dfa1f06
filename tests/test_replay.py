"""The agent's parts: the frame replay buffer gives back exactly the stacks the agent saw."""

from __future__ import annotations

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.modules import RandomPolicy

import gdrl
from gdrl.agent import make_replay_buffer, observation_key

# what DQNLoss reads of a frames agent (gdrl.agent.loss_keys), plus the pose to match samples by
COMPACT = [
    "pixels_stack",
    "action",
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
    ("next", "pixels_stack"),
    "robot_pose",
]


FRAMES = {"observation": "frames"}
FRAMES_PAIR = {"observation": "frames", "frame_pair_state": True}  # and the pair's state
HISTORY = {"observation_history": 3}  # vectors stacked the same way: "observation_stack"


@pytest.mark.parametrize(
    "worlds, batch, max_steps, batches, keys, kind",
    [
        # short episodes: many starts, episodes across collector batches
        (4, 16, 11, 12, None, FRAMES),
        (4, 16, 11, 12, COMPACT, FRAMES),  # only what the loss reads (and the pose matched on)
        # Regression: with 64 worlds, slices cut short by the end of the written data broke the
        # (batch, N) reshape of TorchRL's stacking transform (strict_length=False), in about
        # half of the samples.
        (64, 256, 300, 3, COMPACT, FRAMES),
        (4, 16, 11, 12, None, HISTORY),
        (4, 16, 11, 12, [*COMPACT, "pair_state", ("next", "pair_state")], FRAMES_PAIR),
    ],
)
def test_frame_buffer_restacks_exactly_what_the_agent_saw(
    worlds, batch, max_steps, batches, keys, kind
):
    torch.manual_seed(0)
    env = gdrl.make_env(batch_size=[worlds], pool_size=8, max_steps=max_steps, **kind)
    frames = kind.get("observation") == "frames"
    single, stacked = ("pixels", "pixels_stack") if frames else ("observation", "observation_stack")
    buffer, to_store = make_replay_buffer(env, size=100_000, batch_size=batch, keys=keys)
    collector = Collector(
        env,
        RandomPolicy(env.action_spec),
        frames_per_batch=worlds * 16,
        total_frames=worlds * 16 * batches,
    )
    seen = []
    for data in collector:
        seen.append(data.reshape(-1))
        buffer.extend(to_store(data))
    stored = buffer.storage[:]  # single frames only
    if frames:  # single frames only, stacked at sampling
        assert stacked not in stored.keys() and stored["pixels"].shape[-3] == 1
    else:  # a vector history: the env's stacks, as they were
        assert stored[stacked].shape[-1] == 3 * stored[single].shape[-1]
    seen = torch.cat(seen)
    for _ in range(4):
        sample = buffer.sample()
        assert sample.batch_size == (batch,)
    for i in range(min(batch, 64)):  # find each sampled transition among those collected
        match = (seen["robot_pose"] == sample["robot_pose"][i]).all(-1) & (
            seen["collector", "traj_ids"] == sample["collector", "traj_ids"][i]
        )
        j = int(match.nonzero()[0, 0])
        assert torch.equal(seen[stacked][j], sample[stacked][i])
        assert torch.equal(seen["next", stacked][j], sample["next", stacked][i])
        assert torch.equal(seen["action"][j], sample["action"][i])
        if kind is FRAMES_PAIR:  # the sampled step's own, not its slice's first step's
            assert torch.equal(seen["pair_state"][j], sample["pair_state"][i])
            assert torch.equal(seen["next", "pair_state"][j], sample["next", "pair_state"][i])


def test_observation_key():
    assert observation_key(gdrl.make_env(batch_size=[1], pool_size=2)) == "observation"
    frames = gdrl.make_env(batch_size=[1], pool_size=2, observation="frames")
    assert observation_key(frames) == "pixels_stack"


def test_prioritized_needs_vector_observations():
    env = gdrl.make_env(batch_size=[2], pool_size=2, observation="frames")
    with pytest.raises(ValueError, match="prioritized"):
        make_replay_buffer(env, size=100, batch_size=8, prioritized=True)


def test_compact_vector_buffer_keeps_the_loss_keys():
    env = gdrl.make_env(batch_size=[4], pool_size=2)
    buffer, to_store = make_replay_buffer(
        env, size=100, batch_size=8, keys=["observation", "action", ("next", "reward")]
    )
    data = env.rollout(5, break_when_any_done=False)
    buffer.extend(to_store(data))
    sample = buffer.sample()
    assert set(sample.keys(True, True)) >= {"observation", "action", ("next", "reward")}
    assert "robot_pose" not in sample.keys() and ("next", "lidar_ranges") not in sample.keys(True)
    assert len(buffer) == 20


@pytest.mark.parametrize(
    "kind, keys",
    [
        (HISTORY, None),
        (FRAMES, None),
        (FRAMES, [*COMPACT, "steps_to_next_obs"]),
        (FRAMES_PAIR, [*COMPACT, "steps_to_next_obs", "pair_state", ("next", "pair_state")]),
    ],
)
def test_n_step_targets_read_the_stack_of_the_state_n_steps_on(kind, keys):
    """3-step targets (TorchRL's ``MultiStep``) on a vector history and on frames: each sampled
    transition's stacks are the env's own, its next stack that of the state n steps on (not the
    current stack with the next observation appended), ending with that next observation."""
    from torchrl.data.postprocs import MultiStep

    torch.manual_seed(0)
    env = gdrl.make_env(batch_size=[4], pool_size=8, max_steps=11, **kind)
    frames = kind.get("observation") == "frames"
    single, stacked = ("pixels", "pixels_stack") if frames else ("observation", "observation_stack")
    buffer, to_store = make_replay_buffer(env, size=10_000, batch_size=64, keys=keys, n_steps=3)
    collector = Collector(
        env,
        RandomPolicy(env.action_spec),
        frames_per_batch=64,
        total_frames=64 * 6,
        postproc=MultiStep(gamma=0.99, n_steps=3),
    )
    seen = []
    for data in collector:
        seen.append(data.reshape(-1))
        buffer.extend(to_store(data))
    seen = torch.cat(seen)
    if frames:  # the current stack from single frames, the next one as the env built it
        assert stacked not in buffer.storage[:].keys()
    sample = buffer.sample()
    size = sample[single].shape[-3 if frames else -1]
    assert (sample["steps_to_next_obs"] > 1).any()  # some targets look more than a step on
    if keys is None:
        assert torch.equal(sample["next", stacked][:, -size:], sample["next", single])
    for i in range(len(sample)):
        match = (seen["robot_pose"] == sample["robot_pose"][i]).all(-1) & (
            seen["collector", "traj_ids"] == sample["collector", "traj_ids"][i]
        )
        j = int(match.nonzero()[0, 0])
        assert torch.equal(seen[stacked][j], sample[stacked][i])
        assert torch.equal(seen["next", stacked][j], sample["next", stacked][i])
        if kind is FRAMES_PAIR:  # the state n steps on has its own pair state, as MultiStep set it
            assert torch.equal(seen["next", "pair_state"][j], sample["next", "pair_state"][i])

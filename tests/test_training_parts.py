"""The parts of the training app: phase timers, batch metrics, the agent's state round trip."""

from __future__ import annotations

import time

import pytest
import torch
from tensordict import TensorDict

import gdrl
from gdrl.agent import build_agent
from gdrl.training import PhaseTimer, TrainState, batch_metrics, timed
from tests.conftest import TINY, composed


def test_phase_timer_books_blocks_and_moves_measured_parts():
    timer = PhaseTimer(("env", "policy"))
    with timer("policy"):
        time.sleep(0.02)
    timer.move(0.005, "policy", "env")
    assert timer.seconds["env"] == 0.005
    assert timer.seconds["policy"] >= 0.015
    assert sum(timer.shares().values()) == pytest.approx(1.0)
    assert [x for x in timed(range(3), timer, "env")] == [0, 1, 2]


def test_batch_metrics_of_a_hand_made_batch():
    done = torch.tensor([[False, True], [True, True]]).unsqueeze(-1)
    nxt = TensorDict(
        {
            "done": done,
            "terminated": done,
            "episode_reward": torch.tensor([[0.0, 2.0], [4.0, 6.0]]).unsqueeze(-1),
            "success": torch.tensor([[False, True], [False, False]]).unsqueeze(-1),
            "collision": {
                "robot": torch.tensor([[False, False], [True, False]]).unsqueeze(-1),
                "follower": torch.tensor([[True, False], [False, False]]).unsqueeze(-1),
                "jackknife": torch.tensor([[False, False], [False, True]]).unsqueeze(-1),
            },
            "reward_terms": {"speed": torch.full((2, 2, 1), 0.5)},
        },
        batch_size=[2, 2],
    )
    metrics = batch_metrics(TensorDict({"next": nxt}, batch_size=[2, 2]))
    assert metrics["train/episode_reward"] == pytest.approx(4.0)  # (2 + 4 + 6) / 3 ended
    assert metrics["train/success"] == pytest.approx(1 / 3)
    assert metrics["train/robot_collision"] == pytest.approx(1 / 3)
    assert metrics["train/follower_collision_per_step"] == pytest.approx(0.25)
    assert metrics["train/jackknife_per_step"] == pytest.approx(0.25)
    assert metrics["train/reward_terms/speed"] == 0.5


def test_train_state_round_trip_restores_networks_counters_and_curves():
    cfg = composed(*TINY)
    env = gdrl.make_env(cfg)
    state = TrainState(build_agent(cfg, env, "cpu"), frames=512, updates=3)
    state.curves.add_episodes(512, 1.5, 0.25)
    state.curves.add_loss(3, 0.7)
    state.agent.egreedy.step(50_000)  # a third of the way down the epsilon schedule
    payload = state.state_dict(buffer=False)
    torch.manual_seed(1)  # another initialisation
    other = TrainState(build_agent(cfg, env, "cpu"))
    other.load_state_dict(payload, what="test")
    assert (other.frames, other.updates) == (512, 3)
    assert other.curves == state.curves
    assert float(state.agent.egreedy.eps) < 1.0
    assert float(other.agent.egreedy.eps) == pytest.approx(float(state.agent.egreedy.eps))
    for a, b in zip(state.agent.loss.parameters(), other.agent.loss.parameters(), strict=True):
        assert torch.equal(a, b)


@pytest.mark.parametrize("filled", [300, 1024])  # a third of the buffer, and all of it
def test_the_replay_buffer_is_saved_as_its_filled_part_and_restored_in_place(filled):
    cfg = composed(*TINY, "algo.buffer_size=1024")
    env = gdrl.make_env(cfg)
    agent = build_agent(cfg, env, "cpu")
    rollout = env.rollout(200, break_when_any_done=False)  # 8 worlds x 200 steps
    agent.buffer.extend(agent.to_store(rollout).reshape(-1)[:filled])
    payload = agent.state_dict()
    stored = payload["buffer"]
    assert ("filled" in stored) == (filled < 1024)  # a full storage is saved whole
    torch.manual_seed(1)
    other = build_agent(cfg, env, "cpu")
    other.load_state_dict(payload, what="test")
    assert len(other.buffer) == filled
    assert (other.buffer.storage[:filled] == agent.buffer.storage[:filled]).all()
    assert other.buffer.writer.state_dict() == agent.buffer.writer.state_dict()
    more = agent.to_store(rollout).reshape(-1)[:10]
    agent.buffer.extend(more)
    other.buffer.extend(more)  # the writer goes on from the same place
    assert (
        other.buffer.storage[: len(agent.buffer)] == agent.buffer.storage[: len(agent.buffer)]
    ).all()
    if filled < 1024:  # the saved part is the filled one
        assert stored["filled"].batch_size[0] == filled


def test_the_summary_table_make_train_prints():
    from gdrl.training import summary_table

    summary = {
        "episodes": 64,
        "scenario": "random",
        "reward": "paper",
        "success_rate": 0.875,
        "safe_success_rate": 0.875,
        "robot_collision_rate": 0.015625,
        "follower_collision_rate": 0.109375,
        "jackknife_rate": 0.0,
        "spl": 0.8751,
        "mean_time_to_goal_s": None,  # no success to time
        "train_seconds": 173.4,
    }
    table = summary_table(summary, wall_seconds=184.4)
    lines = {line[2:22].strip(): line[22:].strip() for line in table.splitlines()[1:]}
    assert table.splitlines()[0].startswith("held-out evaluation: 64 episodes, scenario=random")
    assert lines["success"] == "87.5%" and lines["follower collisions"] == "10.9%"
    assert lines["robot collisions"] == "1.6%" and lines["SPL"] == "0.875"
    assert lines["time to goal"] == "-"
    assert lines["wall clock"] == "3:04 (training loop 173 s)" and "snapshot" not in lines
    selected = {**summary, "selected_frames": 500736, "selected_validation_score": 0.96875}
    lines = {
        line[2:22].strip(): line[22:].strip()
        for line in summary_table(selected, 1.0).splitlines()[1:]
    }
    assert lines["snapshot"] == "500736 frames (validation 0.969)"


def test_the_best_snapshot_keeps_the_best_scored_weights_and_restores_them():
    from gdrl.training.selection import BestSnapshot

    actor = torch.nn.Linear(2, 1)
    scores = iter([0.5, 0.8, 0.3, 0.8])
    snapshot = BestSnapshot(actor, lambda: next(scores))
    for frames, value in ((100, 1.0), (200, 2.0), (300, 3.0), (400, 4.0)):
        torch.nn.init.constant_(actor.weight, value)
        snapshot.consider(frames)
    assert snapshot.consider(400) == 0.8  # the same frames are scored once
    assert (snapshot.frames, snapshot.score) == (200, 0.8)  # a tie keeps the earlier
    snapshot.restore()
    assert torch.equal(actor.weight, torch.full((1, 2), 2.0))
    again = BestSnapshot(torch.nn.Linear(2, 1), lambda: 0.0)
    again.load_state_dict(snapshot.state_dict())
    again.restore()
    assert torch.equal(again.actor.weight, actor.weight) and again.history == snapshot.history
    again.load_state_dict(snapshot.state_dict())
    again.resume_last()  # training goes on from the weights the snapshot replaced
    assert torch.equal(again.actor.weight, torch.full((1, 2), 4.0)) and again.last is None
    assert snapshot.facts()["validation_curve"] == [[100, 0.5], [200, 0.8], [300, 0.3], [400, 0.8]]

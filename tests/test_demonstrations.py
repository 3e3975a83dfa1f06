"""Learning from demonstrations: the large-margin loss, the expert's transitions, DQfD updates."""

from __future__ import annotations

import pytest
import torch

from gdrl.agent import build_agent, loss_keys, make_replay_buffer
from gdrl.baselines import LatticePolicy, PursuitPolicy
from gdrl.baselines.demonstrations import collect_demonstrations
from gdrl.config import ConfigError
from gdrl.envs.factory import make_env
from gdrl.objectives import large_margin_loss
from gdrl.train import train
from tests.conftest import TINY, composed


def test_large_margin_loss_known_answers():
    q = torch.tensor([[1.0, 2.0, 0.0], [0.0, 0.0, 5.0]])
    # row 0, expert 1: 2 already leads 1 + 0.8 -> 0; row 1, expert 0: (5 + 0.8) - 0 -> 5.8
    assert large_margin_loss(q, torch.tensor([1, 0]), 0.8) == pytest.approx(2.9)
    # expert 0 in row 0: max(1, 2.8, 0.8) - 1 = 1.8; row 1, expert 2: 0
    assert large_margin_loss(q, torch.tensor([0, 2]), 0.8) == pytest.approx(0.9)
    one_hot = torch.nn.functional.one_hot(torch.tensor([0, 2]), 3)
    assert large_margin_loss(q, one_hot, 0.8) == pytest.approx(0.9)
    assert large_margin_loss(q, torch.tensor([1, 2]), 0.0) == 0.0


@pytest.mark.parametrize(
    "q, action, margin, message",
    [
        (torch.zeros(3), torch.zeros(3, dtype=torch.long), 0.8, "q_values must be"),
        (torch.zeros(3, 2), torch.zeros(2, dtype=torch.long), 0.8, "rows"),
        (torch.zeros(3, 2), torch.zeros(3, dtype=torch.long), -1.0, "margin"),
    ],
)
def test_large_margin_loss_bad_input(q, action, margin, message):
    with pytest.raises(ValueError, match=message):
        large_margin_loss(q, action, margin)


def test_lattice_demonstrations_are_planned_safe_driving():
    env = make_env(batch_size=[4], pool_size=4, seed=0)
    data = collect_demonstrations(env, LatticePolicy(env), 160)
    assert 0 < data.numel() <= 160 and data["planned"].all()
    nxt = data["next"]
    assert not nxt["collision", "robot"].any() and not nxt["collision", "follower"].any()
    assert {"observation", "action", ("next", "reward")} <= set(data.keys(True))


def test_an_expert_without_plans_keeps_every_step():
    env = make_env(batch_size=[4], pool_size=4, seed=0)
    data = collect_demonstrations(env, PursuitPolicy.for_env(env), 30)
    assert data.shape == (32,)  # 8 steps of 4 worlds
    with pytest.raises(ValueError, match="frames"):
        collect_demonstrations(env, PursuitPolicy.for_env(env), 0)


def test_pretraining_imitates_the_expert():
    """A few hundred large-margin updates make the greedy actor pick the expert's actions."""
    cfg = composed(*TINY)
    torch.manual_seed(0)
    env = make_env(cfg)
    agent = build_agent(cfg, env, "cpu")
    data = collect_demonstrations(env, PursuitPolicy.for_env(env), 512)
    agent.demos, to_store = make_replay_buffer(
        env, size=data.numel(), batch_size=128, keys=loss_keys(agent.loss)
    )
    agent.demos.extend(to_store(data))

    def agreement():
        with torch.no_grad():
            chosen = agent.actor(data.select("observation").clone())["action"]
        return (chosen == data["action"]).float().mean()

    before = agreement()
    for group in agent.optimizer.param_groups:
        group["lr"] = 1e-3
    for _ in range(300):
        agent.update(None, agent.demos.sample())
    assert agreement() > max(0.9, before + 0.3), (before, agreement())


def test_a_run_with_demonstrations(tmp_path):
    """The expert is a config group option: any conf/policy baseline (pursuit here: fast)."""
    overrides = (
        "algo.demonstrations.frames=160",
        "algo.demonstrations.pretrain_updates=5",
        "policy@algo.demonstrations.expert=pursuit",
    )
    summary = train(composed(*TINY, *overrides), tmp_path)
    assert summary["frames"] == 1024 and summary["updates"] == 5 + 4 * 2


@pytest.mark.parametrize(
    "override, message",
    [
        ("algo.prioritized=true", "prioritized"),
        ("algo.demonstrations.batch_size=0", "algo.demonstrations.batch_size"),
        ("algo.demonstrations.margin=-1", "algo.demonstrations.margin"),
        ("env.observation=frames model=d3qn", "vector observations"),
    ],
)
def test_bad_demonstration_config(tmp_path, override, message):
    cfg = composed(*TINY, "algo.demonstrations.frames=160", *override.split())
    with pytest.raises(ConfigError, match=message):
        train(cfg, tmp_path)

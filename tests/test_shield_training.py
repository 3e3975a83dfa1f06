"""Training under a shield (``gdrl.train shield=pair``): TorchRL's Collector gathers only
actions the shield leaves, greedy or explored, and the run validates and evaluates under it."""

from __future__ import annotations

import logging
from typing import ClassVar

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.modules import EGreedyModule

from gdrl.agent import build_agent
from gdrl.baselines.model import model_move, model_state
from gdrl.checkpoint import load_checkpoint
from gdrl.evaluate import agent_variant, evaluate_checkpoint
from gdrl.shield import Shield, ShieldedExploration
from gdrl.train import build_envs, report_variant, train
from gdrl.training.selection import make_selection
from tests.conftest import TINY, composed
from tests.test_shield import LEFT, RIGHT, SLOWER, actor, room


def masked_egreedy(env, eps: float):
    return EGreedyModule(
        env.action_spec_unbatched, eps_init=eps, eps_end=eps, action_mask_key="action_mask"
    )


def test_collection_under_the_shield_takes_only_safe_actions_and_explores_them(tmp_path):
    """An agent that would turn hard and slow (a jackknife held): every collected action, its
    own or an explored one, lies in the shield's mask, the mask did rule actions out, and the
    pair never jackknifes; the first frames and epsilon's share are random among the safe."""
    torch.manual_seed(0)
    env = room(tmp_path, start=[5.0, 5.0, 0.0], worlds=4)
    turner = actor(env, LEFT, SLOWER)
    policy = ShieldedExploration(
        Shield(turner, env, knows="pair"), masked_egreedy(env, 0.3), random_frames=40
    )
    collector = Collector(
        env, policy, frames_per_batch=80, total_frames=320, auto_register_policy_transforms=False
    )
    data = torch.cat([batch for batch in collector], dim=1)  # (4 worlds, 80 steps)
    collector.shutdown()
    mask, action = data["action_mask"], data["action"]
    assert mask.gather(-1, action[..., None]).all()  # never an action the shield ruled out
    assert (~mask).any()  # and it did rule some out: the turn held would jackknife
    assert not data["next", "collision", "jackknife"].any()
    values = data["action_value"].masked_fill(~mask, -torch.inf)
    explored = action != values.argmax(-1)  # not the best safe action: epsilon's draws
    assert explored[:, :10].float().mean() > 0.5  # the first 40 frames: all random (4/5 differ)
    assert 0.05 < explored[:, 10:].float().mean() < 0.5  # then about 0.3 * 4/5 of them


def test_random_and_explored_actions_are_drawn_among_the_mask_only(tmp_path):
    """A stand-in shield that proposes LEFT and leaves RIGHT alone: the first frames' random
    actions are all RIGHT; then, at epsilon 0, the shield's own LEFT."""
    env = room(tmp_path, start=[5.0, 5.0, 0.0], worlds=4)

    class OnlyRight:
        policy = torch.nn.Identity()

        def act(self, td, explore):
            td.set("action", torch.full((4,), LEFT))
            return explore(td.set("action_mask", torch.arange(5).expand(4, 5) == RIGHT))

    policy = ShieldedExploration(OnlyRight(), masked_egreedy(env, 0.0), random_frames=8)
    assert [policy(env.reset())["action"].tolist() for _ in range(3)] == [
        [RIGHT] * 4,  # two calls of 4 worlds in the random frames
        [RIGHT] * 4,
        [LEFT] * 4,  # then epsilon 0: the action the shield proposed
    ]


def test_the_shield_keeps_the_plan_of_the_explored_action(tmp_path):
    """Where exploration swapped the shield's action, the shield's plan starts from where the
    action taken puts the pair, so that its backup still applies next step."""
    torch.manual_seed(1)
    env = room(tmp_path, start=[5.0, 5.0, 0.0], worlds=8)
    shield = Shield(actor(env, LEFT, SLOWER), env, knows="pair")
    policy = ShieldedExploration(shield, masked_egreedy(env, 1.0))
    td = env.reset()
    now = model_state(td, env)
    td = policy(td)
    assert (td["action"] != LEFT).any()  # explored away from the shield's own choice
    _, _, _, state = model_move(env, now, td["action"])
    assert torch.equal(shield._plan["state"], state)


def test_shielded_exploration_needs_an_epsilon_greedy_that_reads_the_mask(tmp_path):
    env = room(tmp_path, start=[5.0, 5.0, 0.0])
    plain = EGreedyModule(env.action_spec_unbatched, eps_init=0.1, eps_end=0.1)
    with pytest.raises(ValueError, match="action_mask_key='action_mask'"):
        ShieldedExploration(Shield(actor(env, LEFT), env), plain)


class Recording(ShieldedExploration):
    """The collection policy, recording what each call got and gave."""

    calls: ClassVar[list] = []

    def forward(self, td):
        random = self.random_frames > 0
        td = super().forward(td)
        Recording.calls.append((random, td["action_mask"], td["action"]))
        return td


def test_a_run_under_the_pair_shield_collects_and_is_evaluated_under_it(
    tmp_path, caplog, monkeypatch
):
    monkeypatch.setattr("gdrl.train.ShieldedExploration", Recording)
    Recording.calls = []
    summary = train(composed(*TINY, "shield=pair"), tmp_path)
    cfg = composed(*TINY)
    # every collected step (the collector's own first call is forgotten) came from the shield,
    # within its mask, and the first init_random_frames were its random ones, to the frame
    steps = Recording.calls[1:]
    assert len(steps) * cfg.env.batch_size[0] == cfg.algo.total_frames
    assert all(mask.gather(-1, action[..., None]).all() for _, mask, action in steps)
    random = sum(r for r, _, _ in steps) * cfg.env.batch_size[0]
    assert random == cfg.algo.init_random_frames
    assert summary["trained_shield"] == "pair" and summary["variant"] == "paper + pair shield"
    assert "shield_interventions_per_episode" in summary  # a shielded evaluation counts them
    config = load_checkpoint(tmp_path / "checkpoint.pt")["config"]
    assert agent_variant(config) == "D3QN paper (random-trained, pair shield)"
    with caplog.at_level(logging.WARNING, logger="gdrl.evaluate"):
        bare = evaluate_checkpoint(tmp_path / "checkpoint.pt", tmp_path / "eval", episodes=2)
    assert "trained under shield=pair and is evaluated without it" in caplog.text
    assert bare["variant"] == "D3QN paper (random-trained, pair shield) + no shield"
    Recording.calls = []
    plain = train(composed(*TINY), tmp_path / "plain")
    assert not Recording.calls  # without a shield, the agent's own epsilon-greedy collects
    assert "trained_shield" not in plain and "shield_interventions_per_episode" not in plain
    assert "variant" not in plain  # gdrl.report names it by its reward
    config = load_checkpoint(tmp_path / "plain" / "checkpoint.pt")["config"]
    assert agent_variant(config) == "D3QN paper (random-trained)"


def test_validation_runs_under_the_runs_shield():
    """The snapshot is chosen by how the agent does under its shield: the validation episodes
    are driven by the policy the shield factory returns."""
    cfg = composed(*TINY, "eval.select=best")
    env, _ = build_envs(cfg, torch.device("cpu"))
    agent, calls = build_agent(cfg, env, "cpu"), []

    def recording(policy, guide_dog):
        def drive(td):
            calls.append(td.batch_size[0])
            return policy(td)

        return drive

    make_selection(cfg, agent.actor, "cpu", shield=recording).consider(0)
    assert calls and calls[0] == cfg.eval.episodes  # every validation world, each step


def test_an_agent_is_named_for_the_shield_it_runs_under_beside_the_one_it_trained_under():
    from gdrl.shield import shield_suffix

    assert shield_suffix(None, None) == "" and shield_suffix("pair", "pair") == ""
    assert shield_suffix("crowd", None) == " + crowd shield"
    assert shield_suffix("map", "pair") == " + map shield"
    assert shield_suffix(None, "pair") == " + no shield"


def test_gdrl_report_names_a_run_by_its_variant_or_its_shield():
    assert report_variant(composed("variant=mine", "shield=pair")) == {"variant": "mine"}
    assert report_variant(composed("shield=map", "reward=robot_only")) == {
        "variant": "robot_only + map shield"
    }
    assert report_variant(composed()) == {}

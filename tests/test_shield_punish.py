"""The shield's punishment (``shield.punish``): the steps where the shield ruled out the policy's
own action while another was safe are marked, and a run stores each such action as a
transition that ends with the punishing reward, beside the transitions it took."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import OneHot
from torchrl.modules import EGreedyModule, QValueActor

from gdrl.agent import build_agent, loss_keys
from gdrl.checkpoint import load_checkpoint
from gdrl.config import ConfigError, validate_train_config
from gdrl.evaluate import agent_variant
from gdrl.shield import Shield, punishments
from gdrl.train import build_envs, report_variant, train
from tests.conftest import TINY, composed
from tests.test_shield import FASTER, IDLE, RIGHT, Preference, actor, room


def drive(env, shield, steps: int) -> list:
    """``steps`` shielded steps from a reset: each step's output and the safe actions."""
    td, out = env.reset(), []
    for _ in range(steps):
        safe = shield.safe_actions(td)
        td = shield(td)
        out.append((td.clone(), safe))
        td = env.step(td)["next"]
    return out


def test_a_ruled_out_proposal_is_marked_where_another_action_was_safe(tmp_path):
    """Along the wall, 1.2 m from it, the agent always proposes RIGHT (into the wall): each step
    carries that proposal, and it is marked exactly where the search ruled RIGHT out and found
    another action safe; those steps are the shield's replacements."""
    env = room(tmp_path, start=[3.0, 1.2, 0.0])
    shield = Shield(actor(env, RIGHT, FASTER, IDLE), env, knows="map", horizon=12, primitives=2)
    steps = drive(env, shield, 12)
    marked = 0
    one_hot = one_hot_shield(env)
    for td, safe in steps:
        assert td["shield_proposal"].reshape(-1).tolist() == [RIGHT]  # a categorical action
        expected = bool(safe.any() and not safe[0, RIGHT])
        assert td["shield_unsafe_proposal"].tolist() == [[expected]]
        marked += expected
        # a one-hot actor, its action swapped at random among the safe ones: the proposal is
        # still the policy's own, and marked alike
        out = one_hot.act(
            td.clone(),
            explore=EGreedyModule(
                OneHot(5), eps_init=1.0, eps_end=1.0, action_mask_key="action_mask"
            ),
        )
        assert out["shield_proposal"].tolist() == [[i == RIGHT for i in range(5)]]
        assert out["shield_unsafe_proposal"].tolist() == [[expected]]
    assert marked >= 3  # the scene rules RIGHT out on several steps


def one_hot_shield(env) -> Shield:
    """The map shield over a one-hot Q-value actor that prefers RIGHT, FASTER, IDLE."""
    prefer = QValueActor(Preference(RIGHT, FASTER, IDLE), in_keys=["observation"], spec=OneHot(5))
    return Shield(prefer, env, knows="map", horizon=12, primitives=2)


def test_nothing_is_marked_where_no_action_is_safe(tmp_path):
    """Facing the wall 0.6 m off it at speed, every continuation hits it: the proposal is ruled
    out with every other action, and no step is marked (no safe action to punish against)."""
    env = room(tmp_path, start=[5.0, 0.75, -1.5708])
    shield = Shield(actor(env, FASTER, IDLE), env, knows="map", horizon=12, primitives=2)
    td, safe = drive(env, shield, 1)[0]
    assert not safe.any()
    assert not td["shield_unsafe_proposal"].any()


def batch(marked) -> TensorDict:
    """A collector batch of 2 worlds x 3 steps: observation = step index, action LEFT (0)
    taken, IDLE (1) proposed, the steps ``marked`` ``(2, 3)`` ruled-out proposals."""
    b, t, n = 2, 3, 5
    obs = torch.arange(b * t, dtype=torch.float32).reshape(b, t, 1)
    one_hot = torch.nn.functional.one_hot
    action = one_hot(torch.zeros(b, t, dtype=torch.long), n).bool()
    proposal = one_hot(torch.ones(b, t, dtype=torch.long), n).bool()
    false = torch.zeros(b, t, 1, dtype=torch.bool)
    nxt = {"observation": obs + 100, "reward": torch.full((b, t, 1), 0.5), "done": false,
           "terminated": false, "truncated": torch.ones_like(false)}  # fmt: skip
    return TensorDict(
        {"observation": obs, "action": action, "shield_proposal": proposal,
         "shield_unsafe_proposal": torch.as_tensor(marked)[..., None], "next": nxt},
        batch_size=[b, t],
    )  # fmt: skip


def test_punishments_are_the_marked_proposals_ended_with_the_reward():
    data = batch([[False, True, False], [True, False, True]])
    before = data.clone()
    out = punishments(data, -1.0)
    assert out.batch_size == torch.Size([3])
    assert out["observation"][:, 0].tolist() == [1.0, 3.0, 5.0]  # the marked steps, in order
    assert out["action"].long().argmax(-1).tolist() == [
        1,
        1,
        1,
    ]  # the proposal, not the action taken
    assert out["next", "reward"].tolist() == [[-1.0]] * 3
    assert out["next", "done"].all() and out["next", "terminated"].all()
    assert not out["next", "truncated"].any()
    assert (data == before).all()  # the batch the run stores is left as it was
    assert punishments(batch([[False] * 3] * 2), -1.0).batch_size == torch.Size([0])


def test_a_run_with_punish_stores_each_marked_step_once_more(tmp_path, monkeypatch):
    """``debug=tiny shield=map shield.punish=-1``: the buffer holds the frames collected plus one
    punished transition per marked step, each ending with reward -1."""
    made = []

    def recording(data, reward):
        made.append(punishments(data, reward))
        return made[-1]

    monkeypatch.setattr("gdrl.train.punishments", recording)
    cfg = composed(*TINY, "shield=map", "shield.punish=-1")
    summary = train(cfg, tmp_path)
    extra = torch.cat(made) if made else None
    assert (
        extra is not None and extra.batch_size[0] > 0
    )  # the untrained agent proposes unsafe moves
    assert (extra["next", "reward"] == -1).all() and extra["next", "terminated"].all()
    stored = load_checkpoint(tmp_path / "checkpoint.pt")["buffer"]["filled"]
    frames = composed(*TINY).algo.total_frames
    assert stored.batch_size[0] == frames + extra.batch_size[0]
    assert int((stored["next", "reward"] == -1).sum()) >= extra.batch_size[0]
    # TorchRL's n-step TD target of a punished transition is its reward alone
    env, _ = build_envs(cfg, torch.device("cpu"))
    loss = build_agent(cfg, env, "cpu").loss
    assert float(cfg.algo.n_steps) > 1 and (extra["steps_to_next_obs"] > 1).any()
    target = loss.value_estimator.value_estimate(extra.select(*loss_keys(loss), strict=False))
    assert torch.allclose(target, torch.full_like(target, -1.0))
    # named apart from a run under the same shield without the punishment
    assert summary["variant"] == "paper + map shield, punish -1" and summary["shield_punish"] == -1
    config = load_checkpoint(tmp_path / "checkpoint.pt")["config"]
    assert agent_variant(config) == "D3QN paper (random-trained, map shield, punish -1)"
    assert report_variant(composed(*TINY, "shield=map")) == {"variant": "paper + map shield"}


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["shield.punish=-1"], "needs a shield"),
        (["shield=map", "shield.punish=nan"], "finite reward"),
        (["shield=map", "shield.punish=oops"], "finite reward"),
        (
            ["shield=map", "shield.punish=-1", "env.observation=frames", "model=d3qn"],
            "single transitions",
        ),
    ],
)
def test_punish_settings_are_checked(overrides, message):
    with pytest.raises(ConfigError, match=message):
        validate_train_config(composed(*TINY, *overrides))

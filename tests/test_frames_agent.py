"""The paper's frames pipeline: ``experiment=paper`` (Tables 2-3) and ``experiment=paper_fast``
(its frames and network within an hour), and frames agents with n-step targets."""

from __future__ import annotations

import pytest
from omegaconf import OmegaConf

from gdrl.train import train
from tests.conftest import TINY, composed


def test_paper_experiment_is_one_override():
    cfg = composed("experiment=paper")
    assert cfg.model.name == "d3qn" and cfg.algo.name == "d3qn_paper"
    assert cfg.env.observation == "frames" and cfg.env.frame_stack == 4


def test_paper_fast_keeps_the_papers_observation_and_network():
    """``experiment=paper_fast`` changes the budget's settings only: the frames, their stack and
    Table 2's trunk are the paper's, the algorithm ``d3qn_fast``'s, within an hour."""
    paper, fast = composed("experiment=paper"), composed("experiment=paper_fast")
    for key in ("env.observation", "env.frame_stack", "env.frame_size", "model.name"):
        assert OmegaConf.select(fast, key) == OmegaConf.select(paper, key), key
    assert list(fast.model.network.num_cells) == [16, 32, 32, 64]
    assert fast.algo.name == "d3qn_fast" and 0 < fast.time_limit_min <= 60


@pytest.mark.parametrize("n_steps", [1, 3])
def test_frames_agent_stores_next_stacks_for_n_step_targets(n_steps):
    """A frames agent's buffer keeps single frames, and the next stacks too for n-step targets
    (``MultiStep`` moves them past the slice the sampler restacks from)."""
    from gdrl.agent import build_agent
    from gdrl.envs.factory import make_env

    cfg = composed(*TINY, "experiment=paper_fast", f"algo.n_steps={n_steps}")
    env = make_env(cfg)
    kept = build_agent(cfg, env, "cpu").to_store(env.rollout(3, break_when_any_done=False))
    assert "pixels_stack" not in kept.keys()
    assert (("next", "pixels_stack") in kept.keys(True)) == (n_steps > 1)


def test_frames_train_with_n_step_targets(tmp_path):
    cfg = composed(*TINY, "experiment=paper_fast", "algo.n_steps=3", "algo.total_frames=512")
    summary = train(cfg, tmp_path)
    assert summary["frames"] == 512 and summary["updates"] > 0


def test_frames_run_with_the_paper_network(tmp_path):
    summary = train(composed(*TINY, "experiment=paper", "algo.total_frames=512"), tmp_path)
    assert summary["frames"] == 512
    assert (tmp_path / "checkpoint.pt").is_file()


def test_pair_state_is_the_pairs_sensed_state_step_for_step():
    """``env.frame_pair_state``: beside the frames, the follower's position / (cane + hitch),
    speed / top speed and turn rate / top rate, from the step's own ground truth (an exact cane
    sensor): the pair starts straight, (-1, 0), and the numbers are the vector observation's
    after its LiDAR on the same worlds and actions. A partial reset renews the reset world's
    numbers only."""
    import torch

    import gdrl

    common = {"batch_size": [3], "pool_size": 4, "seed": 5, "cane_sensor": {"noise_std": 0.0}}
    frames = gdrl.make_env(observation="frames", frame_pair_state=True, **common)
    vector = gdrl.make_env(observation="vector", **common)
    beams = vector.observation_spec["observation"].shape[-1] - 7  # then the pair's 4
    kind = frames.base_env.observation_type
    reach = 1.5 + 0.35  # cane_length + hitch of the default robot (igdr)
    assert kind.config.robot.cane_length + kind.config.robot.hitch == reach
    a, b = frames.reset(), vector.reset()
    assert torch.allclose(a["pair_state"][:, :2], torch.tensor([-1.0, 0.0]).expand(3, 2))
    for step in torch.tensor([[4, 1, 2], [4, 4, 0], [1, 1, 1], [0, 3, 4], [2, 2, 2]]):
        a = frames.step(a.set("action", step))["next"]
        b = vector.step(b.set("action", step))["next"]
        pair = a["pair_state"]
        assert torch.equal(pair, b["observation"][:, beams : beams + 4])
        assert torch.allclose(pair[:, 2] * kind.speed_scale, a["speed"].reshape(-1))
        assert torch.allclose(pair[:, 3] * kind.turn_rate_scale, a["turn_rate"].reshape(-1))
        phi = a["hitch_angle"].reshape(-1)  # the follower behind the hitch, at angle phi
        behind = torch.stack((-0.35 - 1.5 * torch.cos(phi), 1.5 * torch.sin(phi)), -1) / reach
        assert torch.allclose(pair[:, :2], behind, atol=1e-5)
    assert (pair[:, 3] != 0).any()  # the turns were seen
    a["_reset"] = torch.tensor([[True], [False], [False]])
    after = frames.reset(a)
    assert torch.allclose(after["pair_state"][0, :2], torch.tensor([-1.0, 0.0]))
    assert torch.equal(after["pair_state"][1:], pair[1:])


def test_frames_agent_reads_the_pair_state_and_trains(tmp_path):
    """The actor reads the stack and the pair state; the buffer keeps the sampled step's pair
    state with its single frames; a run trains, evaluates, and export refuses it in one line."""
    from gdrl.agent import build_agent, observation_keys
    from gdrl.envs.factory import make_env
    from gdrl.export import export_policy, policy_card
    from gdrl.loading import load_trained

    cfg = composed(*TINY, "experiment=paper_fast", "env.frame_pair_state=true")
    env = make_env(cfg)
    assert observation_keys(env) == ["pixels_stack", "pair_state"]
    agent = build_agent(cfg, env, "cpu")
    assert list(agent.actor.in_keys) == ["pixels_stack", "pair_state"]
    kept = agent.to_store(env.rollout(3, break_when_any_done=False))
    assert {"pair_state", ("next", "pair_state")} <= set(kept.keys(True))
    run = composed(
        *TINY, "experiment=paper_fast", "env.frame_pair_state=true", "algo.total_frames=512"
    )
    summary = train(run, tmp_path)
    assert summary["frames"] == 512 and summary["updates"] > 0
    with pytest.raises(ValueError, match="one input") as err:
        export_policy(tmp_path / "checkpoint.pt", tmp_path / "policy.onnx")
    assert "\n" not in str(err.value) and "frame_pair_state" in str(err.value)
    with pytest.raises(ValueError, match="one input"):  # nor a card of a graph it cannot be
        policy_card(load_trained(tmp_path / "checkpoint.pt"))

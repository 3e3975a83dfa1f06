"""The learned guide among people: sight-gated people, the crowd-attention network, each body's
own person terms, the observation history and the crowd experiment's configs."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
import torch

import gdrl
from gdrl.agent import observation_key
from gdrl.envs.config import GuideDogConfig
from gdrl.envs.observations import Percept, VectorPedestriansObservation
from gdrl.envs.rewards import REWARD_TERMS
from gdrl.models import CrowdAttention, CrowdAttentionDQN
from tests.test_pedestrians import room_env

BEAMS = 64


def observe_people(people, ranges, **config):
    """The people part ``(B, K, 4)`` of ``vector_pedestrians`` for people ``(B, N, 4)`` in the
    robot frame and a scan ``ranges`` ``(B, BEAMS)``."""
    cfg = GuideDogConfig(observation="vector_pedestrians", **config)
    kind = VectorPedestriansObservation(
        cfg, speed_scale=1.0, turn_rate_scale=1.0, device=torch.device("cpu")
    )
    b = people.shape[0]
    zeros = torch.zeros(b, 2)
    percept = Percept(ranges, zeros, zeros + 1.0, zeros[:, 0], zeros[:, 0], pedestrians=people)
    out = kind.observe(percept)["observation"]
    return out[:, BEAMS + 7 :].unflatten(-1, (cfg.observed_pedestrians, 4))


def person(x, y, vx=0.0, vy=0.0):
    return [x, y, vx, vy]


def test_the_robot_observes_only_the_people_its_lidar_can_see():
    """A wall ring 2.0 m round the robot: a person 1.5 m ahead is seen; one 3 m to the left,
    behind the wall, is not; with ``pedestrian_visibility=all`` both are. In the open (ranges
    10 m) a person 5 m away is past the 4 m observation range. Seen people come nearest first,
    scaled by the range (4 m) and the top speed (1.4 m/s); the empty slots are zeros."""
    people = torch.tensor([[person(0.0, 3.0), person(1.5, 0.0, -1.4, 0.0), person(5.0, 0.0)]])
    wall = torch.full((1, BEAMS), 2.0)
    seen = observe_people(people, wall)
    expected = torch.tensor([[[1.5 / 4, 0.0, -1.0, 0.0], [0.0] * 4, [0.0] * 4]])
    assert torch.allclose(seen, expected)
    everyone = observe_people(people, wall, pedestrian_visibility="all")
    assert torch.allclose(everyone[0, 1], torch.tensor([0.0, 0.75, 0.0, 0.0]))
    assert torch.allclose(everyone[0, 2], torch.tensor([1.0, 0.0, 0.0, 0.0]))  # clipped
    open_space = observe_people(people, torch.full((1, BEAMS), 10.0))
    assert torch.allclose(open_space[0, 1], torch.tensor([0.0, 0.75, 0.0, 0.0]))
    assert (open_space[0, 2] == 0).all()  # 5 m: out of range


def test_a_person_hidden_behind_another_is_not_seen():
    """The scan stops at the first person's near side (1.2 m), so a second one behind them on the
    same bearing is hidden; the first person's own beam reaches their near side: seen."""
    people = torch.tensor([[person(1.5, 0.0), person(3.0, 0.0)]])
    ranges = torch.full((1, BEAMS), 10.0)
    ranges[0, 0] = 1.2  # beam 0 ahead, on the first person's rim
    seen = observe_people(people, ranges)
    assert torch.allclose(seen[0, 0], torch.tensor([1.5 / 4, 0.0, 0.0, 0.0]))
    assert (seen[0, 1:] == 0).all()
    # one slot: a hidden person nearer than a seen one does not take it
    people = torch.tensor([[person(1.0, 0.0), person(0.0, 2.0)]])
    ranges = torch.full((1, BEAMS), 10.0)
    ranges[0, 0] = 0.5  # a wall 0.5 m ahead
    one = observe_people(people, ranges, observed_pedestrians=1)
    assert torch.allclose(one[0, 0], torch.tensor([0.0, 0.5, 0.0, 0.0]))
    bearing = math.radians(95)  # between beams: the nearest beam (17, at 95.6 degrees) decides
    beside = torch.tensor([[person(2 * math.cos(bearing), 2 * math.sin(bearing))]])
    ranges = torch.full((1, BEAMS), 10.0)
    ranges[0, 17] = 0.5
    assert (observe_people(beside, ranges) == 0).all()
    ranges[0, 17], ranges[0, 16] = 10.0, 0.5
    assert observe_people(beside, ranges)[0, 0].abs().sum() > 0


def test_crowd_attention_is_blind_to_the_order_and_to_empty_slots():
    """SARL's pooling is a weighted sum: permuting the people does not change the Q-values, an
    all-zero slot adds nothing, weights over the present people sum to 1, and a row without
    people pools to zeros."""
    torch.manual_seed(0)
    net = CrowdAttentionDQN(5, beams=BEAMS, people=3)
    own = torch.randn(4, BEAMS + 7)
    people = torch.randn(4, 3, 4)
    people[1, 2] = 0.0  # world 1 sees two people
    people[3] = 0.0  # world 3 sees nobody
    net(torch.cat((own, people.flatten(1)), -1))  # the lazy layers take their sizes
    for p in net.crowd.score.parameters():  # sharp scores: at init every weight is about equal
        torch.nn.init.normal_(p, std=1.0)
    q = net(torch.cat((own, people.flatten(1)), -1))
    weights = net.crowd.last_weights
    assert torch.allclose(weights.sum(-1), torch.tensor([1.0, 1.0, 1.0, 0.0]))
    assert weights[1, 2] == 0 and (weights[3] == 0).all()
    assert (weights[:3].amax(-1) > 0.6).all()  # the test can tell weights apart
    shuffled = people[:, [2, 0, 1]]
    assert torch.allclose(net(torch.cat((own, shuffled.flatten(1)), -1)), q, atol=1e-5)
    pooled = net.crowd(people, own[:, BEAMS:])
    assert (pooled[3] == 0).all() and (pooled[:3].abs().sum(-1) > 0).all()
    q_two = CrowdAttentionDQN(5, beams=BEAMS, people=2)
    q_two.load_state_dict(net.state_dict())  # the weights do not depend on the slot count
    assert torch.allclose(q_two(torch.cat((own[1:2], people[1:2, :2].flatten(1)), -1)), q[1:2])
    assert q.shape == (4, 5)


def test_crowd_attention_names_an_observation_it_cannot_read():
    net = CrowdAttentionDQN(5, beams=BEAMS, people=3)
    with pytest.raises(ValueError, match="vector_pedestrians"):
        net(torch.zeros(2, BEAMS + 7))  # a plain vector: no people in it
    with pytest.raises(ValueError, match="people must be >= 1"):
        CrowdAttentionDQN(5, beams=BEAMS, people=0)
    with pytest.raises(ValueError, match="embed"):
        CrowdAttention(embed=())


def test_each_body_has_its_own_person_terms():
    """The robot 0.1 m into a person, the follower 0.1 m clear of one: the robot's collision and
    proximity are 1, the follower's collision 0 and proximity 1 (within 0.2 m); without people
    every term is 0."""
    speed = torch.zeros(1)
    ctx = SimpleNamespace(
        speed=speed,
        robot_pedestrian_clearance=torch.tensor([-0.1]),
        follower_pedestrian_clearance=torch.tensor([0.1]),
    )
    values = {
        name: REWARD_TERMS[name](ctx).item()
        for name in (
            "robot_pedestrian_collision",
            "robot_pedestrian_proximity",
            "follower_pedestrian_collision",
            "follower_pedestrian_proximity",
        )
    }
    assert values == {
        "robot_pedestrian_collision": 1.0,
        "robot_pedestrian_proximity": 1.0,
        "follower_pedestrian_collision": 0.0,
        "follower_pedestrian_proximity": 1.0,
    }
    ctx.follower_pedestrian_clearance = torch.tensor([0.3])
    assert REWARD_TERMS["follower_pedestrian_proximity"](ctx).item() == 0.0
    empty = SimpleNamespace(
        speed=speed, robot_pedestrian_clearance=None, follower_pedestrian_clearance=None
    )
    assert REWARD_TERMS["follower_pedestrian_collision"](empty).item() == 0.0


@pytest.mark.parametrize("follower_ends", [True, False])
def test_a_person_touching_the_follower_alone(tmp_path, follower_ends):
    """A person on the follower's spot: the env reports the follower's gap below 0 and the
    robot's above, the follower's term is 1 and the robot's 0; the episode ends unless
    ``terminate_on_follower_pedestrian_collision`` is off (the robot-only agent's rule)."""
    env = room_env(tmp_path, count=1, speed=(0.01, 0.01))
    env.reward_config.terminate_on_pedestrian_collision = True
    env.reward_config.terminate_on_follower_pedestrian_collision = follower_ends
    td = env.reset()
    env.crowd.position = td["follower_pose"][:, None, :2].clone()
    env.crowd.goal = env.crowd.position.clone()
    td["action"] = torch.ones(6, dtype=torch.long)
    out = env.step(td)["next"]
    terms = out["reward_terms"]
    assert (terms["follower_pedestrian_collision"] == 1).all()
    assert (terms["robot_pedestrian_collision"] == 0).all()
    assert out["collision", "pedestrian"].all()
    walls = out["collision", "robot"] | out["collision", "follower"]
    assert (out["terminated"] == (walls | follower_ends)).all()
    td = env.reset()  # and the other way round: a person on the robot
    env.crowd.position = td["robot_pose"][:, None, :2].clone()
    env.crowd.goal = env.crowd.position.clone()
    td["action"] = torch.ones(6, dtype=torch.long)
    out = env.step(td)["next"]
    assert (out["reward_terms", "robot_pedestrian_collision"] == 1).all()
    assert (out["reward_terms", "follower_pedestrian_collision"] == 0).all()
    assert out["terminated"].all()  # the robot's own contact ends it under either rule


def test_a_suite_ends_on_the_follower_touching_a_person_whatever_the_contender_trained_with():
    from omegaconf import OmegaConf

    from gdrl.bench import read_suite
    from gdrl.bench.freeze import SUITES_DIR
    from gdrl.bench.run import suite_env

    suite = read_suite(SUITES_DIR / "doorway-v1.npz")
    cfg = OmegaConf.create(
        {
            "env": {"batch_size": [1], "lidar": {"compile": False}},
            "reward": {"terminate_on_follower_pedestrian_collision": False},
        }
    )
    env = suite_env(cfg, suite)
    assert env.reward_config.terminate_on_follower_pedestrian_collision
    assert env.reward_config.terminate_on_pedestrian_collision


def test_the_observation_history_stacks_the_last_vectors_oldest_first():
    """``observation_history=3``: at a reset the first vector three times; after a step the
    stack is (first, first, second); a partial reset restarts only its world's stack."""
    env = gdrl.make_env(
        batch_size=[2], pool_size=4, observation_history=3, lidar={"compile": False}
    )
    td = env.reset()
    first = td["observation"]
    size = first.shape[-1]
    assert torch.equal(td["observation_stack"], first.repeat(1, 3))
    td["action"] = torch.ones(2, dtype=torch.long)
    td = env.step(td)["next"]
    second = td["observation"]
    assert torch.equal(td["observation_stack"], torch.cat((first, first, second), -1))
    td["_reset"] = torch.tensor([True, False]).unsqueeze(-1)
    td = env.reset(td)
    stack = td["observation_stack"]
    assert torch.equal(stack[0], td["observation"][0].repeat(3))
    assert torch.equal(stack[1], torch.cat((first[1], first[1], second[1])))
    assert stack.shape == (2, 3 * size)
    assert observation_key(env) == "observation_stack"


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"pedestrian_visibility": "xray"}, "pedestrian_visibility must be scan or all"),
        ({"observation_history": 0}, "observation_history must be >= 1"),
        ({"observation": "frames", "observation_history": 2}, "for vector observations"),
        ({"observation": "vector", "frame_pair_state": True}, "frame_pair_state is for frames"),
    ],
)
def test_bad_crowd_observation_settings_name_the_key(overrides, message):
    with pytest.raises(ValueError, match=message):
        GuideDogConfig(**overrides).validate("env")


def test_an_old_run_observes_every_person():
    """A run config without ``pedestrian_visibility`` keeps the meaning it was trained with:
    every pedestrian observed."""
    from omegaconf import OmegaConf

    from gdrl.evaluate import with_current_schema

    old = OmegaConf.create({"env": {"observation": "vector_pedestrians"}, "reward": {}})
    assert with_current_schema(old).env.pedestrian_visibility == "all"
    new = OmegaConf.create({"env": {"pedestrian_visibility": "scan"}, "reward": {}})
    assert with_current_schema(new).env.pedestrian_visibility == "scan"


def test_the_crowd_experiment_and_its_ablation_compose():
    """``experiment=crowd``: people, sight-gated, read by the attention network, with the stop
    action and the people-aware reward; ``reward=crowd_robot_only`` zeroes and lets pass exactly
    the follower's terms, walls and people, and keeps the rest of the crowd reward."""
    from tests.conftest import composed

    crowd = composed("experiment=crowd")
    assert crowd.model.name == "crowd_attention" and crowd.env.observation == "vector_pedestrians"
    assert crowd.env.actions.target_speeds[0] == 0.0 and crowd.env.pedestrians.count > 0
    assert crowd.reward.terminate_on_pedestrian_collision
    assert crowd.reward.weights.follower_pedestrian_collision == -1.0
    robot_only = composed("experiment=crowd", "reward=crowd_robot_only").reward
    assert set(robot_only.weights) == set(crowd.reward.weights)
    follower = {"follower_collision", "follower_in_margin", "jackknife"} | {
        "follower_pedestrian_collision",
        "follower_pedestrian_proximity",
    }
    for name, weight in crowd.reward.weights.items():
        assert robot_only.weights[name] == (0.0 if name in follower else weight), name
    assert not robot_only.terminate_on_follower_pedestrian_collision
    assert not robot_only.terminate_on_follower_collision and not robot_only.terminate_on_jackknife
    assert robot_only.terminate_on_pedestrian_collision


def test_a_tiny_crowd_run_trains_loads_and_exports(tmp_path):
    """The crowd experiment end to end at ``debug=tiny``: it trains, its checkpoint loads (a mixed
    pool of one map per scenario) and exports, and the exported graph gives the actor's Q-values."""
    from gdrl.export.graph import export_policy
    from gdrl.loading import load_trained
    from gdrl.train import train
    from tests.conftest import TINY, composed

    train(composed(*TINY, "experiment=crowd", "algo.total_frames=512"), tmp_path)
    trained = load_trained(tmp_path / "checkpoint.pt")
    network = trained.actor.module[0].module
    assert isinstance(network, CrowdAttentionDQN)
    path = export_policy(tmp_path / "checkpoint.pt", tmp_path / "policy.pt2", format="pt2")
    program = torch.export.load(path).module()
    td = trained.env.reset()
    obs = td["observation"].expand(3, -1).clone()
    action, q = program(obs)
    with torch.no_grad():
        expected = network(obs)
    assert torch.allclose(q, expected, atol=1e-5) and torch.equal(action, expected.argmax(-1))


def test_with_a_history_the_attention_reads_the_newest_people_and_state():
    """Two vectors side by side: the pooled crowd is the single-vector network's on the newest
    one, whatever the older vector holds; an observation that is not two whole vectors is named."""
    torch.manual_seed(0)
    one = CrowdAttentionDQN(5, beams=BEAMS, people=2)
    two = CrowdAttentionDQN(5, beams=BEAMS, people=2, history=2)
    old, new = torch.randn(3, BEAMS + 7 + 8), torch.randn(3, BEAMS + 7 + 8)
    one(new), two(torch.cat((old, new), -1))  # the lazy layers take their sizes
    two.crowd.load_state_dict(one.crowd.state_dict())
    _, state, people = two.split(torch.cat((old, new), -1))
    assert torch.equal(state, new[:, BEAMS:-8]) and torch.equal(people.flatten(1), new[:, -8:])
    pooled = two.crowd(people, state)
    _, state1, people1 = one.split(new)
    assert torch.allclose(pooled, one.crowd(people1, state1))
    with pytest.raises(ValueError, match="observation_history=2"):
        two(torch.randn(3, 2 * (BEAMS + 7 + 8) + 1))


def test_the_runtime_sees_the_same_people_as_the_env():
    """The numpy runtime's sight gating is the env's: 256 random scans and crowds, within and
    past the range, many hidden; the people parts agree to float precision."""
    from gdrl.deploy.observation import ObservationBuilder
    from gdrl.export.card import env_card

    env = gdrl.GuideDogEnv(
        batch_size=[1],
        pool_size=1,
        observation="vector_pedestrians",
        observed_pedestrians=3,
        pedestrians={"count": 5},
        lidar={"compile": False},
    )
    builder = ObservationBuilder(env_card(env))
    generator = torch.Generator().manual_seed(0)
    b = 256
    people = torch.cat(
        (
            torch.rand(b, 5, 2, generator=generator) * 10 - 5,
            torch.randn(b, 5, 2, generator=generator),
        ),
        -1,
    )
    ranges = 0.5 + 9.5 * torch.rand(b, BEAMS, generator=generator)
    want = observe_people(people, ranges, observed_pedestrians=3)
    built = builder.build(
        ranges.numpy(), torch.zeros(b).numpy(), torch.zeros(b).numpy(), torch.zeros(b).numpy(),
        torch.ones(b, 2).numpy(), people.numpy(),
    )  # fmt: skip
    got = torch.from_numpy(built[:, BEAMS + 7 :]).unflatten(-1, (3, 4))
    assert torch.allclose(got, want, atol=1e-6)
    seen = (want.abs().sum(-1) > 0).sum(-1)
    assert (seen < 3).float().mean() > 0.3 and (seen > 0).float().mean() > 0.3  # both kinds

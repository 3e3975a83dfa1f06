"""The D3QN network: eq. 7 on known numbers, Table 2 shapes, and the double-DQN target (eq. 6)."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Categorical
from torchrl.modules import QValueActor

from gdrl.agent import make_loss
from gdrl.models import D3QN, DuelingHead, bf16_is_fast, dueling_mlp, paper_conv_trunk
from gdrl.models import d3qn as d3qn_module


def test_eq7_aggregation_on_known_numbers():
    value = torch.tensor([[2.0]])
    advantage = torch.tensor([[1.0, 3.0, -1.0, 5.0, 2.0]])  # mean 2
    q = DuelingHead.aggregate(value, advantage)
    assert q.tolist() == [[1.0, 3.0, -1.0, 5.0, 2.0]]
    head = DuelingHead(3, value_hidden=4, advantage_hidden=6)
    features = torch.randn(2, 8)
    v, a = head.value(features), head.advantage(features)
    assert torch.allclose(head(features), v + a - a.mean(-1, keepdim=True))
    assert head.value[0].out_features == 4 and head.advantage[0].out_features == 6


def test_table2_trunk_shapes():
    trunk = paper_conv_trunk(4)
    convs = [m for m in trunk if isinstance(m, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [16, 32, 32, 64]
    assert all(c.kernel_size == (3, 3) and c.stride == (1, 1) for c in convs)
    assert sum(isinstance(m, torch.nn.MaxPool2d) for m in trunk) == 4
    assert trunk(torch.zeros(2, 4, 64, 64)).shape == (2, 64 * 4 * 4)  # 64 -> 32 -> 16 -> 8 -> 4


def test_trunk_pools_before_relu_with_table2_values_and_gradients():
    """Pool-then-ReLU is Table 2's ReLU-then-pool exactly, forward and backward."""
    torch.manual_seed(0)
    trunk = paper_conv_trunk(4)
    layers = list(trunk)
    assert [type(m) for m in layers[:3]] == [torch.nn.Conv2d, torch.nn.MaxPool2d, torch.nn.ReLU]
    table2 = torch.nn.Sequential(
        *[layers[i + j] for i in range(0, 12, 3) for j in (0, 2, 1)], layers[12]
    )  # the same modules, ReLU before each pool
    x = torch.randn(3, 4, 64, 64)
    ours = trunk(x)
    ours.square().sum().backward()
    grads = [p.grad.clone() for p in trunk.parameters()]
    trunk.zero_grad()
    reference = table2(x)
    reference.square().sum().backward()
    assert torch.equal(ours, reference)
    for ours_grad, p in zip(grads, table2.parameters(), strict=True):
        assert torch.equal(ours_grad, p.grad)
    assert (ours == 0).any() and (ours > 0).any()  # the ReLU acted


def test_d3qn_takes_uint8_frames_and_any_batch_shape():
    net = D3QN(5, frame_stack=4, value_hidden=512, advantage_hidden=512)
    frames = torch.randint(0, 256, (3, 2, 4, 64, 64), dtype=torch.uint8)
    q = net(frames)
    assert q.shape == (3, 2, 5)
    assert torch.equal(q, net(frames.float() / 255))  # the same scaling, in either layout
    with pytest.raises(ValueError, match="num_actions"):
        D3QN(0)


def test_d3qn_joins_a_state_vector_to_its_conv_features():
    """``forward(frames, state)``: the streams' first layers read the trunk's 1,024 features and
    then the state's 4 numbers; the state moves the Q-values, and with its 4 columns of weights
    zeroed it no longer does."""
    torch.manual_seed(0)
    net = D3QN(5, frame_stack=4)
    frames = torch.randint(0, 256, (3, 2, 4, 64, 64), dtype=torch.uint8)
    state = torch.rand(3, 2, 4) * 2 - 1
    q = net(frames, state)
    assert q.shape == (3, 2, 5)
    assert not torch.allclose(q, net(frames, -state))
    features = 64 * 4 * 4  # Table 2's trunk on 64 x 64: 64 channels of 4 x 4
    for stream in (net.head.value, net.head.advantage):
        assert stream[0].in_features == features + 4
        with torch.no_grad():
            stream[0].weight[:, features:] = 0
    assert torch.allclose(net(frames, state), net(frames, -state))


def test_bf16_trunk_keeps_float32_q_values_close_to_fp32():
    torch.manual_seed(0)
    fp32 = D3QN(5, frame_stack=4)
    bf16 = D3QN(5, frame_stack=4, trunk_dtype="bfloat16")
    bf16.load_state_dict(fp32.state_dict())  # the same weights, only the trunk's precision differs
    frames = torch.randint(0, 256, (8, 4, 64, 64), dtype=torch.uint8)
    q16 = bf16(frames)
    assert q16.dtype == torch.float32 and q16.shape == (8, 5)
    # the trunk's features: bf16 keeps 8 mantissa bits, about 2^-8 relative error per op
    x = frames.float() / 255
    with torch.autocast("cpu", dtype=torch.bfloat16):
        f16 = bf16.features(x)
    f32 = fp32.features(x)
    assert f16.dtype == torch.bfloat16
    assert ((f16.float() - f32).norm() / f32.norm()).item() < 0.01
    # the head runs in float32 on the cast features: bf16(frames) == head(features in float32)
    assert torch.allclose(q16, bf16.head(f16.float()), atol=1e-6)
    q16.sum().backward()  # gradients flow through the autocast trunk to float32 weights
    assert bf16.features[0].weight.grad.dtype == torch.float32
    with pytest.raises(ValueError, match="trunk_dtype"):
        D3QN(5, trunk_dtype="float16")


@pytest.mark.parametrize("fast", [True, False])
def test_auto_trunk_runs_bf16_only_where_the_device_has_bf16_kernels(fast, monkeypatch):
    monkeypatch.setitem(d3qn_module._BF16_FAST, "cpu", fast)
    net = D3QN(5, frame_stack=4, trunk_dtype="auto")
    seen = []
    net.features[0].register_forward_hook(lambda module, args, out: seen.append(out.dtype))
    q = net(torch.randint(0, 256, (2, 4, 64, 64), dtype=torch.uint8))
    assert seen == [torch.bfloat16 if fast else torch.float32] and q.dtype == torch.float32
    assert net.bf16(torch.zeros(1, device="meta")) is False  # no bf16 kernels known there


def test_the_cpu_bf16_query_is_onednns(monkeypatch):
    monkeypatch.delitem(d3qn_module._BF16_FAST, "cpu", raising=False)
    assert bf16_is_fast("cpu") == torch.ops.mkldnn._is_mkldnn_bf16_supported()


def test_dueling_mlp_is_torchrl_and_uses_eq7():
    net = dueling_mlp(9, num_cells=[32], feature_size=16, head_hidden=8)
    x = torch.randn(4, 70)
    features = net.features(x)
    a, v = net.advantage(features), net.value(features)
    assert torch.allclose(net(x), v + a - a.mean(-1, keepdim=True))


class Table(torch.nn.Module):
    """A Q-network whose output is a lookup table of the state id (for known-answer targets)."""

    def __init__(self, q: torch.Tensor):
        super().__init__()
        self.q = torch.nn.Parameter(q.clone())

    def forward(self, observation):
        return self.q[observation[..., 0].long()]


def _loss_value(double_dqn: bool) -> float:
    # Online Q(s') = [1, 5, 2] picks action 1; the target net says Q_target(s', 1) = 0.5, while
    # max_a Q_target(s') = 4 (action 2). Q(s, a=0) = 0, r = 1, gamma = 0.9.
    online = torch.tensor([[0.0, 0.0, 0.0], [1.0, 5.0, 2.0]])
    target = torch.tensor([[0.0, 0.0, 0.0], [3.0, 0.5, 4.0]])
    actor = QValueActor(Table(online), in_keys=["observation"], spec=Categorical(3))
    loss = make_loss(actor, gamma=0.9, loss_function="smooth_l1", double_dqn=double_dqn)
    loss.target_value_network_params["module", "0", "module", "q"].data.copy_(target)
    batch = TensorDict(
        {
            "observation": torch.tensor([[0.0]]),
            "action": torch.tensor([0]),
            "next": {
                "observation": torch.tensor([[1.0]]),
                "reward": torch.tensor([[1.0]]),
                "done": torch.tensor([[False]]),
                "terminated": torch.tensor([[False]]),
            },
        },
        batch_size=[1],
    )
    return loss(batch)["loss"].item()


def huber(x: float) -> float:
    return 0.5 * x * x if abs(x) < 1 else abs(x) - 0.5


@pytest.mark.filterwarnings("ignore:No target network updater")
def test_double_dqn_target_on_known_numbers():
    # eq. 6: y = r + gamma Q_target(s', argmax_a Q(s', a)) = 1 + 0.9 * 0.5 = 1.45
    assert _loss_value(double_dqn=True) == pytest.approx(huber(1.45))
    # plain DQN: y = r + gamma max_a Q_target(s', a) = 1 + 0.9 * 4 = 4.6
    assert _loss_value(double_dqn=False) == pytest.approx(huber(4.6))

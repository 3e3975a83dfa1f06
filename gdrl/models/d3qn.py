"""The paper's Double Dueling DQN network (§3.3, Table 2, eq. 7) and a dueling MLP for vectors.

TorchRL's ``DuelingCnnDQNet`` has no pooling and ties the value and advantage heads to one
hidden size, so the Table 2 network is assembled here from ``torch.nn`` convolutions and
TorchRL's ``MLP`` heads. The vector network is TorchRL's ``DuelingMlpDQNet``. Both aggregate as
eq. 7: ``Q = V + A - mean_a A``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torchrl.modules import MLP
from torchrl.modules.models.models import DuelingMlpDQNet  # not re-exported by torchrl.modules

__all__ = ["D3QN", "TRUNK_DTYPES", "DuelingHead", "bf16_is_fast", "dueling_mlp", "paper_conv_trunk"]

TRUNK_DTYPES = ("float32", "bfloat16", "auto")
_BF16_FAST: dict[str, bool] = {}  # by device type; filled on a first, eager forward


def bf16_is_fast(device_type: str) -> bool:
    """Whether bf16 convolutions run on native kernels on ``device_type``: a CUDA card with bf16,
    or a CPU on which oneDNN has bf16 kernels (AVX-512 BF16 or AMX). Elsewhere oneDNN emulates
    bf16, and the D3QN trunk's forward and backward ran 6.4x slower than in float32 (an AVX2
    EPYC, ``docs/performance.md``). Asked once per device type."""
    if device_type not in _BF16_FAST:
        if device_type == "cuda":
            _BF16_FAST[device_type] = bool(torch.cuda.is_bf16_supported())
        elif device_type == "cpu":  # torch has no public query; its own tests use this one
            _BF16_FAST[device_type] = bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
        else:
            _BF16_FAST[device_type] = False
    return _BF16_FAST[device_type]


def paper_conv_trunk(
    in_channels: int,
    num_cells: Sequence[int] = (16, 32, 32, 64),
    kernel_size: int = 3,
    pool: int = 2,
) -> nn.Sequential:
    """Table 2's feature extractor: per layer a ``kernel_size`` conv (stride 1, same padding),
    ReLU and a ``pool`` x ``pool`` max-pool (stride ``pool``); flattened at the end.

    The ReLU runs after the max-pool: the two commute exactly (a max of ReLUs is the ReLU of the
    max, and so are their gradients), and on the pooled activations it touches a quarter of the
    memory. The convolutions keep their places (0, 3, 6, ...), and with them the parameters'
    names.
    """
    layers: list[nn.Module] = []
    channels = in_channels
    for out in num_cells:
        layers += [
            nn.Conv2d(channels, out, kernel_size, stride=1, padding=kernel_size // 2),
            nn.MaxPool2d(pool, stride=pool),
            nn.ReLU(),
        ]
        channels = out
    layers.append(nn.Flatten(start_dim=-3))
    return nn.Sequential(*layers)


class DuelingHead(nn.Module):
    """Value and advantage streams on shared features, combined as eq. 7.

    Each stream is a TorchRL ``MLP`` with one hidden layer of its own size and ReLU; the value
    stream ends in 1 output, the advantage stream in ``num_actions``.
    """

    def __init__(
        self, num_actions: int, value_hidden: int = 256, advantage_hidden: int = 256
    ) -> None:
        super().__init__()
        if num_actions < 1:
            raise ValueError(f"num_actions must be >= 1, got {num_actions}")
        self.value = MLP(out_features=1, num_cells=[value_hidden], activation_class=nn.ReLU)
        self.advantage = MLP(
            out_features=num_actions, num_cells=[advantage_hidden], activation_class=nn.ReLU
        )

    @staticmethod
    def aggregate(value: Tensor, advantage: Tensor) -> Tensor:
        """Eq. 7: ``Q(s, a) = V(s) + A(s, a) - mean_a A(s, a)``."""
        return value + advantage - advantage.mean(dim=-1, keepdim=True)

    def forward(self, features: Tensor) -> Tensor:
        return self.aggregate(self.value(features), self.advantage(features))


class D3QN(nn.Module):
    """The paper's D3QN for stacked frames ``(..., N, H, W)``; uint8 frames are scaled to [0, 1].

    ``forward(frames, state=None)``: a ``state`` vector ``(..., K)`` (the env's ``pair_state``,
    ``env.frame_pair_state``) joins the conv features before the streams, whose first layers
    are lazy, so any ``K`` fits.

    Args:
        num_actions: outputs of the advantage stream (the env's action count).
        frame_stack: input channels, the N of the paper's "last N frames".
        num_cells, kernel_size, pool: the conv trunk (Table 2: 16, 32, 32, 64 filters of 3 x 3,
            2 x 2 max-pools).
        value_hidden, advantage_hidden: hidden units of each stream (the text says 256, the
            table 512).
        trunk_dtype: ``"float32"``, or ``"bfloat16"`` to run the conv trunk under autocast
            (oneDNN's bf16 kernels on CPUs with AMX or AVX-512 bf16, tensor cores on GPUs), or
            ``"auto"``: bfloat16 where the device has those kernels (:func:`bf16_is_fast`),
            float32 elsewhere. The features are cast back to float32, so the value and
            advantage streams, the Q-values and the TD targets keep float32 precision.
        channels_last: keep the conv trunk's weights and its input in the channels-last memory
            layout (NHWC), which oneDNN's convolutions run faster on the CPU (1.6x per update,
            ``docs/performance.md``); the same maths in another layout.
    """

    def __init__(
        self,
        num_actions: int,
        frame_stack: int = 4,
        num_cells: Sequence[int] = (16, 32, 32, 64),
        kernel_size: int = 3,
        pool: int = 2,
        value_hidden: int = 256,
        advantage_hidden: int = 256,
        trunk_dtype: str = "float32",
        channels_last: bool = True,
    ) -> None:
        super().__init__()
        if frame_stack < 1:
            raise ValueError(f"frame_stack must be >= 1, got {frame_stack}")
        if trunk_dtype not in TRUNK_DTYPES:
            raise ValueError(f"trunk_dtype must be one of {TRUNK_DTYPES}, got {trunk_dtype!r}")
        self.trunk_dtype = trunk_dtype
        self.features = paper_conv_trunk(frame_stack, num_cells, kernel_size, pool)
        self.channels_last = channels_last
        if channels_last:
            self.features.to(memory_format=torch.channels_last)
        self.head = DuelingHead(num_actions, value_hidden, advantage_hidden)

    def bf16(self, frames: Tensor) -> bool:
        """Whether the trunk runs in bfloat16 on the device of ``frames``."""
        if self.trunk_dtype == "auto":
            return bf16_is_fast(frames.device.type)
        return self.trunk_dtype == "bfloat16"

    def forward(self, frames: Tensor, state: Tensor | None = None) -> Tensor:
        batch = frames.shape[:-3]
        frames = frames.reshape(-1, *frames.shape[-3:])
        if self.channels_last:  # before the scaling: uint8 frames move 1 byte an element, not 4
            frames = frames.contiguous(memory_format=torch.channels_last)
        if frames.dtype == torch.uint8:
            frames = frames / 255.0  # to float32 in one pass, in the layout it has
        with torch.autocast(frames.device.type, dtype=torch.bfloat16, enabled=self.bf16(frames)):
            features = self.features(frames).float()
        if state is not None:
            features = torch.cat((features, state.reshape(features.shape[0], -1).float()), dim=-1)
        return self.head(features).reshape(*batch, -1)


def dueling_mlp(
    num_actions: int,
    num_cells: Sequence[int] = (256, 256),
    feature_size: int = 256,
    head_hidden: int = 256,
) -> DuelingMlpDQNet:
    """TorchRL's ``DuelingMlpDQNet`` with ReLU: an MLP trunk, then value and advantage streams."""
    return DuelingMlpDQNet(
        num_actions,
        mlp_kwargs_feature={
            "num_cells": list(num_cells),
            "out_features": feature_size,
            "activation_class": nn.ReLU,
            "activate_last_layer": True,
        },
        mlp_kwargs_output={"depth": 1, "num_cells": head_hidden, "activation_class": nn.ReLU},
    )

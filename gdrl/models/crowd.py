"""A dueling Q-network that reads a crowd: SARL's attention over people, beside a LiDAR trunk.

SARL (Chen et al., "Crowd-Robot Interaction", ICRA 2019) embeds each person together with the
robot's own state, scores each embedding against the crowd's mean embedding, and pools the
people by the softmax of the scores, so the network reads any number of people in any order.
Here that pooled crowd feature sits beside an MLP trunk over the rest of the observation (the
LiDAR scan, the follower, speed, turn rate and the targets), and the paper's dueling head (eq. 7)
reads both. TorchRL has no set or attention encoder for Q-networks, so the pooling is written
here from TorchRL ``MLP`` blocks.

The observation is ``vector_pedestrians``'s: ``(B, D)`` with the ``people`` slots of
``person_features`` values each at its end, zeros in an empty slot (a person at the robot's own
centre with the robot's velocity cannot be seen, so all-zero marks "nobody"). The ``state``
values before the people are the robot's own state (everything after the ``beams`` LiDAR ranges).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn
from torchrl.modules import MLP

from gdrl.models.d3qn import DuelingHead

__all__ = ["CrowdAttention", "CrowdAttentionDQN"]


class CrowdAttention(nn.Module):
    """SARL's pooling: ``(B, P, F)`` people and ``(B, S)`` robot state to a ``(B, out)`` crowd
    feature; a row without people gives zeros.

    Each person ``i`` is embedded with the state, ``e_i = MLP([s, p_i])``; its score is
    ``MLP([e_i, mean_j e_j])`` over the people present; the feature is ``sum_i softmax_i h_i`` with
    ``h_i = MLP(e_i)``. :attr:`last_weights` keeps the attention of the last call (zeros for an
    empty slot), for a researcher to see whom the policy attends to.
    """

    def __init__(self, embed: Sequence[int] = (64, 64), out_features: int = 64) -> None:
        super().__init__()
        if not embed:
            raise ValueError("embed needs at least one layer size")
        self.embed = MLP(
            out_features=embed[-1],
            num_cells=list(embed[:-1]),
            activation_class=nn.ReLU,
            activate_last_layer=True,
        )
        self.score = MLP(out_features=1, num_cells=[embed[-1]], activation_class=nn.ReLU)
        self.value = MLP(out_features=out_features, num_cells=[embed[-1]], activation_class=nn.ReLU)
        self.last_weights: Tensor | None = None

    def forward(self, people: Tensor, state: Tensor) -> Tensor:
        present = people.ne(0).any(dim=-1)  # (B, P)
        count = present.sum(-1, keepdim=True).clamp_min(1).unsqueeze(-1)  # (B, 1, 1)
        joint = torch.cat((state.unsqueeze(-2).expand(*people.shape[:-1], -1), people), dim=-1)
        e = self.embed(joint)  # (B, P, E)
        mean = (e * present.unsqueeze(-1)).sum(-2, keepdim=True) / count
        score = self.score(torch.cat((e, mean.expand_as(e)), dim=-1)).squeeze(-1)  # (B, P)
        score = score.masked_fill(~present, float("-inf"))
        # a row without people: every score -inf; its weights are set to 0, not NaN
        weights = torch.softmax(score, dim=-1).nan_to_num(0.0)
        if not torch.compiler.is_compiling():  # torch.compile and torch.export: no side effect
            self.last_weights = weights.detach()
        return (weights.unsqueeze(-1) * self.value(e)).sum(-2)


class CrowdAttentionDQN(nn.Module):
    """The dueling Q-network over ``vector_pedestrians`` (module docstring).

    ``beams`` LiDAR ranges lead the observation and ``people`` x ``person_features`` values end it;
    the rest is the robot's state. The trunk (``num_cells``, then ``feature_size``) reads the
    observation without the people; :class:`CrowdAttention` reads the people with the state.
    With ``history`` (``env.observation_history``) K vectors side by side, the attention reads the
    newest one's people and state, the trunk everything else.
    """

    def __init__(
        self,
        num_actions: int,
        *,
        beams: int,
        people: int,
        person_features: int = 4,
        num_cells: Sequence[int] = (256, 256),
        feature_size: int = 256,
        embed: Sequence[int] = (64, 64),
        crowd_features: int = 64,
        head_hidden: int = 256,
        history: int = 1,
    ) -> None:
        super().__init__()
        for name, value in (
            ("beams", beams),
            ("people", people),
            ("person_features", person_features),
            ("history", history),
        ):
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        self.beams, self.people, self.person_features = beams, people, person_features
        self.history = history
        self.trunk = MLP(
            out_features=feature_size,
            num_cells=list(num_cells),
            activation_class=nn.ReLU,
            activate_last_layer=True,
        )
        self.crowd = CrowdAttention(embed, crowd_features)
        self.head = DuelingHead(num_actions, head_hidden, head_hidden)

    def split(self, observation: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """``(everything but the newest people, the newest robot state, the newest people
        (..., P, F))``; with a ``history`` of K vectors side by side the newest is the last."""
        size = self.people * self.person_features
        frame = observation.shape[-1] // self.history
        if frame <= self.beams + size or frame * self.history != observation.shape[-1]:
            raise ValueError(
                f"an observation of {observation.shape[-1]} values is not {self.history} "
                f"vector(s) of {self.beams} beams, a state and {self.people} people of "
                f"{self.person_features} values: is it env.observation=vector_pedestrians with "
                f"env.observed_pedestrians={self.people} and env.observation_history="
                f"{self.history}?"
            )
        own = observation[..., :-size]
        newest = observation[..., -frame:]
        people = newest[..., -size:].unflatten(-1, (self.people, self.person_features))
        return own, newest[..., self.beams : -size], people

    def forward(self, observation: Tensor) -> Tensor:
        own, state, people = self.split(observation)
        batch = own.shape[:-1]  # the crowd reads (B, P, F): fold any leading dims
        crowd = self.crowd(
            people.reshape(-1, *people.shape[-2:]), state.reshape(-1, state.shape[-1])
        )
        features = torch.cat((self.trunk(own), crowd.reshape(*batch, -1)), dim=-1)
        return self.head(features)

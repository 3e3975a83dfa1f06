"""Networks a researcher may reuse: the paper's D3QN, a dueling MLP and a crowd-attention
dueling network. No dependency on the app."""

from gdrl.models.crowd import CrowdAttention, CrowdAttentionDQN
from gdrl.models.d3qn import (
    D3QN,
    TRUNK_DTYPES,
    DuelingHead,
    bf16_is_fast,
    dueling_mlp,
    paper_conv_trunk,
)

__all__ = [
    "D3QN",
    "TRUNK_DTYPES",
    "CrowdAttention",
    "CrowdAttentionDQN",
    "DuelingHead",
    "bf16_is_fast",
    "dueling_mlp",
    "paper_conv_trunk",
]

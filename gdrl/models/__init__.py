"""Networks a researcher may reuse: the paper's D3QN and a dueling MLP. No dependency on the app."""

from gdrl.models.d3qn import D3QN, DuelingHead, dueling_mlp, paper_conv_trunk

__all__ = ["D3QN", "DuelingHead", "dueling_mlp", "paper_conv_trunk"]

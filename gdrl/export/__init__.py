"""A trained agent for a robot: the greedy Q-network exported to ONNX or ``torch.export``.

``python -m gdrl.export checkpoint=PATH format=onnx|pt2 output=FILE`` (or
:func:`export_policy`) writes the graph and a JSON sidecar, ``FILE.json``
(:func:`policy_card`): the observation layout, the beam angles, the action set with its speed
levels and turn radius, and gdrl's version. :mod:`gdrl.deploy` runs an ONNX file with its
sidecar on numpy and onnxruntime alone.

The graph takes the observation the agent reads (``observation`` ``(B, D)`` float32, or
``pixels_stack`` ``(B, 4, 64, 64)`` uint8) with a dynamic batch, and returns ``action``
``(B,)`` int64 and ``q_values`` ``(B, A)`` float32. It is traced under TorchRL's
DETERMINISTIC exploration: no epsilon-greedy is in it. An agent that reads more than one key (frames
with ``env.frame_pair_state``) is refused.
"""

from __future__ import annotations

from gdrl.export.card import policy_card
from gdrl.export.graph import FORMATS, GreedyPolicy, export_policy

__all__ = ["FORMATS", "GreedyPolicy", "export_policy", "policy_card"]

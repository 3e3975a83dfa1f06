"""An exported policy on a robot, with numpy and onnxruntime alone (no torch, torchrl or hydra).

:class:`GuidePolicy` loads ``policy.onnx`` and its sidecar ``policy.onnx.json``
(``python -m gdrl.export``); each :meth:`GuidePolicy.act` builds the observation the env would
from sensor readings in SI units (:class:`ObservationBuilder`: a LaserScan's ranges resampled
to the policy's beams, the cane's hitch angle, speed, turn rate and the local target in the
robot frame), runs the Q-network and returns the action with the speed and turn-rate command
the env's action set gives for it (:class:`Commander`, which keeps the speed level between
calls).
"""

from __future__ import annotations

from gdrl.deploy.commands import Command, Commander
from gdrl.deploy.observation import ObservationBuilder, resample_scan
from gdrl.deploy.runtime import Decision, GuidePolicy, load_card

__all__ = [
    "Command",
    "Commander",
    "Decision",
    "GuidePolicy",
    "ObservationBuilder",
    "load_card",
    "resample_scan",
]

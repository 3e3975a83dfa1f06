"""The greedy policy as a graph: TorchRL's actor traced by ``torch.export``, saved as ``.pt2``
or translated to ONNX (``torch.onnx.export(..., dynamo=True)``)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from gdrl.agent import observation_key
from gdrl.export.card import policy_card, single_input
from gdrl.loading import TrainedAgent, load_trained

__all__ = ["FORMATS", "GreedyPolicy", "export_policy"]

FORMATS = ("onnx", "pt2")
OUTPUTS = ("action", "q_values")


class GreedyPolicy(torch.nn.Module):
    """``observation -> (action, q_values)``: the greedy actor on plain tensors, as an exported
    graph's signature wants them (the actor itself reads and writes a TensorDict)."""

    def __init__(self, actor, in_key: str) -> None:
        super().__init__()
        self.actor, self.in_key = actor, in_key

    def forward(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        td = TensorDict({self.in_key: observation}, batch_size=observation.shape[:1])
        out = self.actor(td)
        return out["action"], out["action_value"]


def export_policy(
    checkpoint: str | Path, output: str | Path, format: str = "onnx", *, trust: bool = False
) -> Path:
    """Exports ``checkpoint``'s greedy policy to ``output`` in ``format`` (``onnx`` or ``pt2``)
    and writes its sidecar to ``output`` + ``.json``; returns ``output``. ``trust`` loads a
    checkpoint that pickles objects (:func:`gdrl.checkpoint.load_checkpoint`)."""
    if format not in FORMATS:
        raise ValueError(f"format: unknown export format {format!r}; choose one of {FORMATS}")
    output = Path(output)
    trained = load_trained(checkpoint, trust=trust)
    program = trace(trained)
    output.parent.mkdir(parents=True, exist_ok=True)
    if format == "pt2":
        torch.export.save(program, output)
    else:
        for name in ("onnxscript", "onnx_ir", "torch.onnx"):  # their per-pass INFO lines
            logging.getLogger(name).setLevel(logging.WARNING)
        key = observation_key(trained.env)
        onnx = torch.onnx.export(
            program, input_names=[key], output_names=list(OUTPUTS), dynamo=True, verbose=False
        )
        onnx.save(str(output))
    card = policy_card(trained, format=format)
    Path(f"{output}.json").write_text(json.dumps(card, indent=2))
    return output


def trace(trained: TrainedAgent) -> torch.export.ExportedProgram:
    """The greedy actor of ``trained`` under ``torch.export``, with a dynamic batch."""
    key = single_input(trained)
    example = trained.env.observation_spec[key].zero()
    example = example.expand(2, *example.shape[1:]).clone()  # a batch of 2: not specialised to 1
    module = GreedyPolicy(trained.actor, key).eval()
    batch = torch.export.Dim("batch", min=1, max=1 << 20)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        return torch.export.export(module, (example,), dynamic_shapes=({0: batch},))

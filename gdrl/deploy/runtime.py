"""An exported ONNX policy run by onnxruntime, from sensor readings to a (v, omega) command."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gdrl.deploy.commands import Commander
from gdrl.deploy.observation import ObservationBuilder, resample_scan
from gdrl.deploy.sidecar import read_card

__all__ = ["Decision", "GuidePolicy", "load_card"]


@dataclass(frozen=True)
class Decision:
    """One decision: the action, its name, the command it gives and what the network saw."""

    action: int
    name: str  # e.g. "LEFT", as the action set names it
    speed_level: int
    speed: float  # [m/s] a Twist's linear.x
    turn_rate: float  # [rad/s] a Twist's angular.z
    q_values: np.ndarray  # (A,)
    observation: np.ndarray  # (D,)


def load_card(path: str | Path) -> dict[str, Any]:
    """The sidecar of an exported policy, checked (:func:`gdrl.deploy.sidecar.check_card`):
    ``path`` itself if it is the ``.json``, else ``path`` + ``.json``."""
    path = Path(path)
    card = path if path.suffix == ".json" else Path(f"{path}.json")
    if not card.is_file():
        raise FileNotFoundError(
            f"policy sidecar {card} does not exist (python -m gdrl.export writes it)"
        )
    return read_card(card)  # checked as data: SidecarError names the file and the key


class GuidePolicy:
    """``policy.onnx`` with its sidecar: observation, greedy action and command.

    Args:
        path: the ``.onnx`` file written by ``python -m gdrl.export``.
        threads: onnxruntime's intra-op threads (1 is fastest for one small network).
    """

    def __init__(self, path: str | Path, *, threads: int = 1) -> None:
        import onnxruntime as ort

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"policy file {path} does not exist")
        self.card = load_card(path)
        if self.card.get("format") != "onnx":
            raise ValueError(
                f"{path}: the runtime runs onnx exports, this sidecar says "
                f"format={self.card.get('format')!r}"
            )
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        self.session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        self.input_name = self.card["input"]["name"]
        self.input_dtype = np.dtype(self.card["input"]["dtype"])
        self.commander = Commander(self.card)
        kind = self.card.get("observation", {}).get("kind")
        self.builder = ObservationBuilder(self.card) if kind != "frames" else None
        self._history: list[np.ndarray] = []  # the last observations, with a history > 1

    def q_values(self, observation) -> tuple[np.ndarray, np.ndarray]:
        """``(action (B,), q_values (B, A))`` of a batch of observations as the env gives them
        (``observation`` float32 or ``pixels_stack`` uint8)."""
        x = np.ascontiguousarray(observation, dtype=self.input_dtype)
        want = tuple(self.card["input"]["shape"][1:])
        if x.shape[1:] != want:
            raise ValueError(
                f"{self.input_name}: expected shape (B, {', '.join(map(str, want))}), got {x.shape}"
            )
        action, q = self.session.run(None, {self.input_name: x})
        return action, q

    def reset(self) -> None:
        """A new episode: the speed level back to its initial value, the history cleared."""
        self.commander.reset()
        self._history = []

    def _stacked(self, obs: np.ndarray) -> np.ndarray:
        """With ``observation.history`` k > 1: the last k observations side by side, oldest
        first, an episode's first repeated (as the env's ``CatFrames``)."""
        k = self.builder.history
        if k == 1:
            return obs
        self._history = [*(self._history or [obs] * k)[1:], obs]
        return np.concatenate(self._history, axis=-1)

    def act(
        self,
        ranges,
        *,
        hitch_angle: float,
        speed: float,
        turn_rate: float,
        targets,
        angle_min: float | None = None,
        angle_increment: float | None = None,
        range_min: float = 0.0,
        range_max: float = float("inf"),
        pedestrians=None,
    ) -> Decision:
        """One decision from readings in SI units (:meth:`ObservationBuilder.build`). With
        ``angle_min`` and ``angle_increment`` (a LaserScan's), ``ranges`` is resampled to the
        policy's beams; without them it must be those beams already. ``ranges`` may also be a
        ROS ``LaserScan`` message (anything with its ``ranges``, ``angle_min``,
        ``angle_increment``, ``range_min`` and ``range_max``)."""
        if self.builder is None:
            raise ValueError("a frames policy: give its pixels_stack to q_values()")
        if hasattr(ranges, "angle_increment"):  # a LaserScan
            scan = ranges
            ranges, angle_min, angle_increment = scan.ranges, scan.angle_min, scan.angle_increment
            range_min, range_max = scan.range_min, scan.range_max
        if angle_min is not None or angle_increment is not None:
            if angle_min is None or angle_increment is None:
                raise ValueError("give both angle_min and angle_increment, or neither")
            b = self.builder
            ranges = resample_scan(
                ranges,
                angle_min,
                angle_increment,
                b.beam_angles,
                b.max_range,
                range_min=range_min,
                range_max=range_max,
            )
        obs = self.builder.build(ranges, hitch_angle, speed, turn_rate, targets, pedestrians)
        obs = self._stacked(obs)
        action, q = self.q_values(obs[None])
        a = int(action[0])
        cmd = self.commander.command(a, speed, turn_rate)
        return Decision(
            a, self.commander.names[a], cmd.speed_level, cmd.speed, cmd.turn_rate, q[0], obs
        )

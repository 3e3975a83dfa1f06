"""The vector observation from sensor readings, in numpy (:mod:`gdrl.envs.observations` is
the torch original; a test checks that both give the same vector for the same readings)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["ObservationBuilder", "resample_scan"]

VECTOR_KINDS = ("vector", "vector_clearance", "vector_pedestrians")


def resample_scan(
    ranges,
    angle_min: float,
    angle_increment: float,
    beam_angles,
    max_range: float,
    *,
    range_min: float = 0.0,
    range_max: float = float("inf"),
) -> np.ndarray:
    """A scan of any beam count and angle range (a ROS ``LaserScan``'s ``ranges``,
    ``angle_min``, ``angle_increment``, ``range_min``, ``range_max``) resampled to
    ``beam_angles`` [rad, counter-clockwise, 0 ahead].

    Each beam takes the nearest return among the scan's rays closest to it (no obstacle is
    lost between beams), or the nearest ray's where none is. Invalid returns (NaN, inf, outside
    ``[range_min, range_max]``) read as ``max_range``; every range is clipped to it.
    """
    ranges = np.asarray(ranges, dtype=np.float64).reshape(-1)
    beams = np.asarray(beam_angles, dtype=np.float64).reshape(-1)
    if ranges.size == 0:
        raise ValueError("lidar_ranges: the scan is empty")
    if not angle_increment or not np.isfinite(angle_increment):
        raise ValueError(f"angle_increment must be a finite non-zero angle, got {angle_increment}")
    valid = np.isfinite(ranges) & (ranges >= range_min) & (ranges <= range_max)
    ranges = np.where(valid, ranges, max_range).clip(0.0, max_range)
    two_pi = 2 * np.pi
    angles = np.mod(angle_min + angle_increment * np.arange(ranges.size), two_pi)
    # each ray to its closest beam (beams are evenly spaced from 0), the minimum per beam
    spacing = two_pi / beams.size
    owner = np.rint(np.mod(angles - beams[0], two_pi) / spacing).astype(int) % beams.size
    out = np.full(beams.size, np.inf)
    np.minimum.at(out, owner, ranges)
    empty = ~np.isfinite(out)
    if empty.any():  # a coarser scan than the policy's beams: the nearest ray
        gap = np.abs(np.angle(np.exp(1j * (beams[empty, None] - angles[None, :]))))
        out[empty] = ranges[gap.argmin(1)]
    return out.astype(np.float32)


class ObservationBuilder:
    """Builds a ``vector`` (``vector_clearance``, ``vector_pedestrians``) observation from a
    sidecar ``card``.

    Readings may have leading batch dimensions; :meth:`build` returns ``(..., D)`` float32.
    """

    def __init__(self, card: dict[str, Any]) -> None:
        kind = card.get("observation", {}).get("kind")
        if kind not in VECTOR_KINDS:
            raise ValueError(
                f"observation.kind={kind!r}: the runtime builds {VECTOR_KINDS} observations; "
                "give a frames policy its pixels_stack with GuidePolicy.q_values"
            )
        self.kind = kind
        self.layout = {part["name"]: part for part in card["observation"]["layout"]}
        self.beams = card["lidar"]["beams"]
        self.beam_angles = np.asarray(card["lidar"]["angles_rad"], dtype=np.float64)
        self.max_range = float(card["lidar"]["max_range_m"])
        self.obs_range = float(card["lidar"]["observation_range_m"])
        self.cane = float(card["pair"]["cane_length_m"])
        self.hitch = float(card["pair"]["hitch_offset_m"])
        self.follower_radius = float(card["pair"].get("follower_radius_m", 0.0))
        self.targets = sum(name.startswith("target_") for name in self.layout)
        self.pedestrians = sum(name.startswith("pedestrian_") for name in self.layout)
        # a card without a rule: every person observed (policies trained so)
        self.sight = card["observation"].get("pedestrian_visibility", {"rule": "all"})
        self.history = int(card["observation"].get("history", 1))

    def build(self, lidar_ranges, hitch_angle, speed, turn_rate, targets, pedestrians=None):
        """``lidar_ranges`` ``(..., beams)`` [m] at the policy's beam angles (see
        :func:`resample_scan`), ``hitch_angle`` [rad] (0 with the cane straight behind, positive
        with the person to the robot's left), ``speed`` [m/s], ``turn_rate`` [rad/s],
        ``targets`` ``(..., K, 2)`` or ``(..., 2)`` [m]: the local target and the next ones, in
        the robot frame (x ahead, y left); ``pedestrians`` ``(..., N, 4)``: position [m] and
        velocity [m/s] in the robot frame, for ``vector_pedestrians``."""
        ranges = np.asarray(lidar_ranges, dtype=np.float32)
        if ranges.shape[-1:] != (self.beams,):
            raise ValueError(
                f"lidar_ranges: expected {self.beams} ranges at the policy's beam angles, got "
                f"shape {ranges.shape}; resample a LaserScan with resample_scan"
            )
        batch = ranges.shape[:-1]
        phi = np.asarray(hitch_angle, dtype=np.float32).reshape(batch)
        follower = np.stack((-self.hitch - self.cane * np.cos(phi), self.cane * np.sin(phi)), -1)
        parts = [
            np.minimum(ranges / self.obs_range, 1.0),
            np.clip(follower / (self.cane + self.hitch), -1.0, 1.0),
            np.asarray(speed, np.float32).reshape(*batch, 1) / self.layout["speed"]["scale"],
            np.asarray(turn_rate, np.float32).reshape(*batch, 1)
            / self.layout["turn_rate"]["scale"],
            self._targets(targets, batch),
        ]
        if self.kind == "vector_clearance":
            parts.append(self._clearance(ranges, follower))
        if self.kind == "vector_pedestrians":
            parts.append(self._pedestrians(pedestrians, batch, ranges))
        return np.concatenate(parts, axis=-1).astype(np.float32)

    def _targets(self, targets, batch) -> np.ndarray:
        targets = np.asarray(targets, dtype=np.float32)
        if targets.shape == (*batch, 2):
            targets = targets[..., None, :]
        if targets.ndim != len(batch) + 2 or targets.shape[-1] != 2:
            raise ValueError(f"targets: expected (..., K, 2) or (..., 2) [m], got {targets.shape}")
        if targets.shape[-2] < self.targets:  # the last target repeats, as the env's list does
            pad = np.repeat(targets[..., -1:, :], self.targets - targets.shape[-2], axis=-2)
            targets = np.concatenate((targets, pad), axis=-2)
        targets = targets[..., : self.targets, :]
        distance = np.maximum(np.linalg.norm(targets, axis=-1, keepdims=True), 1e-6)
        where = np.concatenate((targets / distance, np.minimum(distance / self.obs_range, 1)), -1)
        return where.reshape(*batch, 3 * self.targets)

    def _visible(self, people, distance, ranges) -> np.ndarray:
        """Whom the robot sees, as ``VectorPedestriansObservation.visible``: everyone (``all``),
        or (``scan``) those within the observation range whose nearest beam reaches their near
        side."""
        if self.sight["rule"] == "all":
            return np.ones(distance.shape, bool)
        bearing = np.arctan2(people[..., 1], people[..., 0]) % (2 * np.pi)
        beam = np.round(bearing * (self.beams / (2 * np.pi))).astype(np.int64) % self.beams
        reach = np.take_along_axis(ranges, beam, axis=-1)
        near_side = distance - self.sight["radius_m"] - self.sight["tolerance_m"]
        return (distance <= self.obs_range) & (reach >= near_side)

    def _clearance(self, ranges, follower) -> np.ndarray:
        """The follower's gap to the nearest return / observation range, and the direction to
        that return, as ``VectorClearanceObservation``."""
        angles = self.beam_angles.astype(np.float32)
        returns = ranges[..., None] * np.stack((np.cos(angles), np.sin(angles)), -1)
        offset = returns - follower[..., None, :]
        distance = np.linalg.norm(offset, axis=-1)
        beam = distance.argmin(-1)[..., None]
        nearest = np.take_along_axis(distance, beam, axis=-1)
        direction = np.take_along_axis(offset, beam[..., None], axis=-2)[..., 0, :]
        direction = direction / np.maximum(nearest, 1e-6)
        gap = np.clip((nearest - self.follower_radius) / self.obs_range, -1.0, 1.0)
        return np.concatenate((gap, direction), axis=-1).astype(np.float32)

    def _pedestrians(self, people, batch, ranges) -> np.ndarray:
        k = self.pedestrians
        people = np.zeros((*batch, 0, 4), np.float32) if people is None else np.asarray(people)
        if people.shape[-1] != 4:
            raise ValueError(f"pedestrians: expected (..., N, 4), got {people.shape}")
        distance = np.linalg.norm(people[..., :2], axis=-1)
        seen = self._visible(people, distance, ranges)
        order = np.argsort(np.where(seen, distance, np.inf), axis=-1, kind="stable")[..., :k]
        nearest = np.take_along_axis(people, order[..., None], axis=-2)
        scale = self.layout["pedestrian_0"]["scale"]
        nearest = np.clip(nearest / np.array([scale[0]] * 2 + [scale[1]] * 2), -1.0, 1.0)
        nearest = nearest * np.take_along_axis(seen, order, axis=-1)[..., None]
        pad = [(0, 0)] * len(batch) + [(0, k - nearest.shape[-2]), (0, 0)]
        return np.pad(nearest, pad).reshape(*batch, 4 * k).astype(np.float32)

"""Settings of the follower models (``env.follower``); every value says its unit and source."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = [
    "FOLLOWER_MODELS",
    "CompliantConfig",
    "FollowerConfig",
    "LeashConfig",
    "WalkerConfig",
]

FOLLOWER_MODELS = ("rigid", "compliant", "leash", "walker", "mixed")


@dataclass
class CompliantConfig:
    """The handle held by a compliant arm: the person a mass on a spring-damper around the
    rigid cane's follower position, stiffer along the cane than across it."""

    mass: float = 70.0  # [kg] an adult
    # [N/m] along the cane and across it: the order of the human arm's endpoint stiffness in
    # the horizontal plane (hundreds of N/m; Mussa-Ivaldi, Hogan and Bizzi 1985)
    stiffness: tuple[float, float] = (600.0, 300.0)
    damping_ratio: float = 0.7  # [1] per axis; 1 is critical

    def validate(self, prefix: str) -> None:
        if not self.mass > 0 or len(self.stiffness) != 2 or not min(self.stiffness) > 0:
            raise ValueError(f"{prefix}: mass and both stiffness values must be > 0")
        if not self.damping_ratio >= 0:
            raise ValueError(f"{prefix}.damping_ratio must be >= 0, got {self.damping_ratio}")


@dataclass
class LeashConfig:
    """A tether of at most ``robot.cane_length``: taut, it pulls the person along it as the cane
    would; slack, the person walks towards the robot at their own speed (Xiao et al., ICRA 2021,
    leash-guided hybrid physical interaction)."""

    slack: float = 0.3  # [m] the person walks up to cane_length - slack from the hitch
    walking_speed: float = 0.5  # [m/s] the person's own pace while the leash is slack

    def validate(self, prefix: str, robot) -> None:
        # walked up to L - slack, the person must clear the robot's rear edge (the hitch's line)
        # at every hitch angle short of the jackknife: (L - slack) cos(phi_max) >= radius
        phi = min(robot.max_hitch_angle, 1.5)
        longest = robot.cane_length - robot.follower_radius / math.cos(phi)
        if not 0 <= self.slack <= longest:
            raise ValueError(
                f"{prefix}.slack must be in [0, {longest:.3f}] m (the person walked up to "
                f"cane_length - slack stays clear of the robot short of a jackknife), got {self.slack}"
            )
        if not self.walking_speed >= 0:
            raise ValueError(f"{prefix}.walking_speed must be >= 0, got {self.walking_speed}")


@dataclass
class WalkerConfig:
    """A person who walks after the handle's pull with a reaction lag, up to their own top
    speed, swaying sideways with their gait."""

    reaction_lag: float = 0.35  # [s] time constant of the response to the pull (0.2-0.5 s)
    top_speed: float = 0.5  # [m/s] the person's fastest walk, to catch up after a lag
    # [m] and [Hz]: sideways sway of the body with each stride, a few centimetres at about the
    # stride frequency of a slow walk
    sway_amplitude: float = 0.03
    sway_frequency: float = 0.6

    def validate(self, prefix: str) -> None:
        if not self.reaction_lag > 0 or not self.top_speed > 0:
            raise ValueError(f"{prefix}: reaction_lag and top_speed must be > 0")
        if not self.sway_amplitude >= 0 or not self.sway_frequency >= 0:
            raise ValueError(f"{prefix}: sway_amplitude and sway_frequency must be >= 0")


@dataclass
class FollowerConfig:
    """How the person moves behind the robot (``env.follower``): ``model`` is one of
    :data:`FOLLOWER_MODELS`; ``mixed`` draws one of ``mixture`` per world and episode."""

    model: str = "rigid"
    mixture: tuple[str, ...] = ("rigid", "compliant", "leash", "walker")
    substeps: int = 8  # [count] the leash model's steps per dt
    compliant: CompliantConfig = field(default_factory=CompliantConfig)
    leash: LeashConfig = field(default_factory=LeashConfig)
    walker: WalkerConfig = field(default_factory=WalkerConfig)

    def validate(self, prefix: str, robot) -> None:
        if self.model not in FOLLOWER_MODELS:
            raise ValueError(f"{prefix}.model must be one of {FOLLOWER_MODELS}, got {self.model!r}")
        bad = [m for m in self.mixture if m not in FOLLOWER_MODELS[:-1]]
        if bad or not self.mixture:
            raise ValueError(
                f"{prefix}.mixture must name some of {FOLLOWER_MODELS[:-1]}, got {self.mixture}"
            )
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f"{prefix}.substeps must be an integer >= 1, got {self.substeps}")
        used = self.used  # a model's settings are checked where it runs
        if "compliant" in used:
            self.compliant.validate(f"{prefix}.compliant")
        if "leash" in used:
            self.leash.validate(f"{prefix}.leash", robot)
        if "walker" in used:
            self.walker.validate(f"{prefix}.walker")

    @property
    def used(self) -> set[str]:
        """The models that move people: ``model``, or the ``mixture`` of ``mixed``."""
        return set(self.mixture) if self.model == "mixed" else {self.model}

    def check_step(self, prefix: str, dt: float, limit: float) -> None:
        """The person's own pace must not carry them past ``limit`` [m] a step (half the
        smallest body: no tunnelling through a wall between two checks)."""
        for key, speed in (("leash.walking_speed", self.leash.walking_speed),
                           ("walker.top_speed", self.walker.top_speed)):  # fmt: skip
            if key.split(".")[0] in self.used and speed * dt > limit:
                raise ValueError(
                    f"{prefix}.{key}={speed} m/s: {speed * dt:.3f} m a step exceeds {limit:.3f} "
                    "m, half the smallest body extent (tunnelling)"
                )

"""What a guide robot's user calls safe, in one place.

:mod:`gdrl.safety.rule` is the rule: an episode is a *safe success* when it reached the goal and
neither the robot, the cane nor the follower touched an obstacle or a person, and the pair never
jackknifed, whatever the reward ended the episode on. The evaluation's summary, the comparison
table, the report and the gym env's ``info`` all score by it. :mod:`gdrl.safety.cane` measures
the cane's own contacts, which the env checks only when ``env.collide_cane`` makes them part of
the follower's.
"""

from gdrl.safety.cane import cane_contacts
from gdrl.safety.rule import (
    CONTACT_FLAGS,
    contact_flags,
    is_safe_success,
    safe_success_rate,
    touched,
)

__all__ = [
    "CONTACT_FLAGS",
    "cane_contacts",
    "contact_flags",
    "is_safe_success",
    "safe_success_rate",
    "touched",
]

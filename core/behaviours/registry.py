"""The nine behaviour implementations of the paper's Sect. IV, as data.

Only task behaviours earn fitness; the organiser must discover when the auxiliary ones pay.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class BehaviourId(IntEnum):
    """Stable integer ids the compiled kernels dispatch on."""

    STRAIGHT_WANDER = 0  # B1.1
    DRUNKARDS_WALK = 1  # B1.2
    ROTATE_AWAY_STOP = 2  # B2.1
    ROTATE_AWAY_RECEDE = 3  # B2.2
    GRAZING = 4  # B2.3
    EXPONENTIAL_CHARGING = 5  # B3.1
    DELAYED_LINEAR_CHARGING = 6  # B3.2
    ROTATIONAL_SCOUTING = 7  # B4.1
    SEEKING_SCOUTING = 8  # B4.2


@dataclass(frozen=True)
class BehaviourInfo:
    code: str
    id: BehaviourId
    name: str
    family: str  # wander | avoid | charge | scout
    is_task: bool
    reads_sensors: bool

    @property
    def charges(self) -> bool:
        return self.family == "charge"


BEHAVIOURS: dict[str, BehaviourInfo] = {
    info.code: info
    for info in (
        BehaviourInfo(
            "B1.1", BehaviourId.STRAIGHT_WANDER, "straight-line wandering", "wander", True, False
        ),
        BehaviourInfo("B1.2", BehaviourId.DRUNKARDS_WALK, "drunkard's walk", "wander", True, False),
        BehaviourInfo(
            "B2.1", BehaviourId.ROTATE_AWAY_STOP, "rotate away and stop", "avoid", False, True
        ),
        BehaviourInfo(
            "B2.2", BehaviourId.ROTATE_AWAY_RECEDE, "rotate away and recede", "avoid", False, True
        ),
        BehaviourInfo("B2.3", BehaviourId.GRAZING, "grazing", "avoid", False, True),
        BehaviourInfo(
            "B3.1", BehaviourId.EXPONENTIAL_CHARGING, "exponential charging", "charge", False, False
        ),
        BehaviourInfo(
            "B3.2",
            BehaviourId.DELAYED_LINEAR_CHARGING,
            "delayed linear charging",
            "charge",
            False,
            False,
        ),
        BehaviourInfo(
            "B4.1", BehaviourId.ROTATIONAL_SCOUTING, "rotational scouting", "scout", False, False
        ),
        BehaviourInfo(
            "B4.2", BehaviourId.SEEKING_SCOUTING, "seeking scouting", "scout", False, False
        ),
    )
}

BEHAVIOUR_CODES: tuple[str, ...] = tuple(BEHAVIOURS)


def behaviour(code: str) -> BehaviourInfo:
    """Look a behaviour up by its paper code, e.g. 'B2.1'."""
    try:
        return BEHAVIOURS[code]
    except KeyError:
        known = ", ".join(BEHAVIOUR_CODES)
        raise ValueError(f"unknown behaviour {code!r}; choose from {known}") from None

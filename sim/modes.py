"""Choices a scene makes once, turned into enums when the Model is built so nothing re-reads scene values."""
from __future__ import annotations

from enum import IntEnum


class SelfCollision(IntEnum):
    """simulation.self_collision. The scene keeps its own values (true/false/"reference"/"neighbours"); the
    Model holds this."""
    OFF = 0
    REFERENCE = 1  # the reference's rule: a mass sees only masses in its own hash box
    NEIGHBOURS = 2  # also the 26 boxes around

    @property
    def label(self) -> str:
        """"off" / "reference" / "neighbours": the name a log records (its solver JSON keeps these bytes)."""
        return self.name.lower()

    @classmethod
    def from_scene(cls, value) -> "SelfCollision":
        """From a normalised scene's value: true is the reference's rule, false is off."""
        if isinstance(value, cls):
            return value
        if value is True:
            return cls.REFERENCE
        if value is False:
            return cls.OFF
        for mode in cls:
            if value == mode.label:  # a string; bools and ints were dealt with above, never compared here
                return mode
        raise ValueError(f"simulation.self_collision: unknown mode {value!r}")

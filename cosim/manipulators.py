"""Manipulators: what changes a running simulation from outside its components.

Like libcosim's manipulators, one is asked before every macro step what to set. The scenario's
timed events are one: at the first t_k >= t_event it sets the event's variables.
"""

from __future__ import annotations

from collections.abc import Callable


class Manipulator:
    """The interface: ``before_step(t, set_values)`` and, for checkpoints, its progress."""

    def before_step(self, t: float, set_values: Callable[[dict], None]) -> None:
        """Called before the macro step at t; ``set_values({(comp, var): value})`` applies."""

    def progress(self) -> object:
        """How far it has got, as JSON data (a checkpoint saves it)."""
        return 0

    def restore(self, progress: object) -> None:
        """Continue from a checkpoint's ``progress``; 0 starts over."""


class TimedEvents(Manipulator):
    """The scenario's events, each applied before the step at the first t >= its time."""

    def __init__(self, events) -> None:
        self.events = sorted(events, key=lambda e: e.t)
        self.done = 0

    def before_step(self, t: float, set_values: Callable[[dict], None]) -> None:
        while self.done < len(self.events) and self.events[self.done].t <= t + 1e-9:
            set_values(self.events[self.done].values)
            self.done += 1

    def progress(self) -> int:
        return self.done

    def restore(self, progress: object) -> None:
        self.done = int(progress)

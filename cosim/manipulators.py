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

    def check_progress(self, progress: object, t_last: float) -> str | None:
        """Why a checkpoint's ``progress`` cannot be this manipulator's after the step at
        ``t_last``; None if it can."""
        return None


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

    def due(self, t: float) -> int:
        """How many events apply at or before the step at t."""
        return sum(e.t <= t + 1e-9 for e in self.events)

    def check_progress(self, progress: object, t_last: float) -> str | None:
        if not isinstance(progress, int) or isinstance(progress, bool):
            return f"the event index must be an integer, got {str(progress)[:40]!r}"
        if progress != self.due(t_last):
            return (f"event index {progress} does not fit the step at t={t_last:g} s, where "
                    f"{self.due(t_last)} of the {len(self.events)} events have applied")
        return None

"""Manipulators: what changes a running simulation from outside its components.

Like libcosim's manipulators, one is asked before every macro step what to set. The scenario's
timed events are one: at the first t_k >= t_event (``due``, the one rule) it sets the event's
variables.
"""

from __future__ import annotations

from collections.abc import Callable


class Manipulator:
    """The interface: ``before_step(t, set_values)`` and, for checkpoints, its progress."""

    records = True  # what it sets goes to summary.json's 'applied' (signal samples do not)

    def before_step(self, t: float, set_values: Callable[[dict], None]) -> None:
        """Called before the macro step at t; ``set_values({(comp, var): value})`` applies."""

    def attach(self, components: dict) -> None:
        """The run's instances ({name: Component}), once initialized, before the first step
        (for a manipulator that reads them: never to call them during another's step)."""

    def progress(self) -> object:
        """How far it has got, as JSON data (a checkpoint saves it)."""
        return 0

    def restore(self, progress: object) -> None:
        """Continue from a checkpoint's ``progress``; 0 starts over."""

    def check_progress(self, progress: object, t_last: float) -> str | None:
        """Why a checkpoint's ``progress`` cannot be this manipulator's after the step at
        ``t_last``; None if it can."""
        return None


EVENT_SLACK = 1e-9  # s: an event at 60.0000000001 still applies at the step at 60


def due(t_event: float, t: float) -> bool:
    """The event rule: an event at ``t_event`` applies before the step at ``t``, or earlier."""
    return t_event <= t + EVENT_SLACK


class TimedEvents(Manipulator):
    """The scenario's events, each applied before the step at the first t >= its time."""

    def __init__(self, events) -> None:
        self.events = sorted(events, key=lambda e: e.t)
        self.done = 0

    def before_step(self, t: float, set_values: Callable[[dict], None]) -> None:
        while self.done < len(self.events) and due(self.events[self.done].t, t):
            set_values(self.events[self.done].values)
            self.done += 1

    def applied_before(self, time_of: Callable[[int], float], k_next: int) -> list:
        """(time, values) of the events applied before step ``k_next``, each at the step the
        rule chose (for a run resumed from a checkpoint)."""
        out = []
        for e in self.events:
            lo, hi = 0, k_next  # the first k with due(e.t, time_of(k)), by bisection
            while lo < hi:
                mid = (lo + hi) // 2
                lo, hi = (lo, mid) if due(e.t, time_of(mid)) else (mid + 1, hi)
            if lo < k_next:
                out.append((time_of(lo), e.values))
        return out

    def progress(self) -> int:
        return self.done

    def restore(self, progress: object) -> None:
        self.done = int(progress)

    def due(self, t: float) -> int:
        """How many events apply at or before the step at t."""
        return sum(due(e.t, t) for e in self.events)

    def check_progress(self, progress: object, t_last: float) -> str | None:
        if not isinstance(progress, int) or isinstance(progress, bool):
            return f"the event index must be an integer, got {str(progress)[:40]!r}"
        if progress != self.due(t_last):
            return (f"event index {progress} does not fit the step at t={t_last:g} s, where "
                    f"{self.due(t_last)} of the {len(self.events)} events have applied")
        return None

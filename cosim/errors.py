"""The master's error types."""

from __future__ import annotations

import difflib


class ConfigError(ValueError):
    """Bad user input (scenario, system, FMU, --set): one line naming the file, key and fix."""


class RunsFailedError(RuntimeError):
    """Runs of a batch (the reproduction) did not complete; nothing was built from them."""


def suggest(word: str, choices, what: str = "valid") -> str:
    """'; did you mean X?' or the list of valid choices."""
    choices = sorted(choices)
    close = difflib.get_close_matches(word, choices, n=3)
    if close:
        return "; did you mean " + " or ".join(repr(c) for c in close) + "?"
    shown = ", ".join(choices[:12]) + (" ..." if len(choices) > 12 else "")
    return f"; {what}: {shown}"

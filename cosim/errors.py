"""The master's error types."""

from __future__ import annotations

import difflib
import errno
import os
import re

MAX_MESSAGE = 600  # characters: a message is one readable line, whatever the input held
# C0 and C1 control characters and DEL (terminal escapes: a title, a cleared screen) and the
# bidirectional overrides that reorder what a terminal shows.
_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")


def printable(text: str) -> str:
    """``text`` with every control character escaped (\\x1b, \\u202e): safe on a terminal."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m[0]):02x}" if ord(m[0]) < 0x100
                        else f"\\u{ord(m[0]):04x}", text)


class ConfigError(ValueError):
    """Bad user input (scenario, system, FMU, --set): one line naming the file, key and fix."""

    def __init__(self, message: str, limit: int = MAX_MESSAGE) -> None:
        """``limit``: the line's length at most (a list of every gap of a slot may need more
        than the usual ``MAX_MESSAGE``, and is bounded by its contract)."""
        message = printable(" ".join(str(message).split()))  # one line, whatever it held
        if len(message) > limit:
            half = limit // 2
            message = f"{message[:half]} ... {message[-half:]}"
        super().__init__(message)


class Note(UserWarning):
    """What the master did as documented that the user should know of (a unit conversion, a
    dropped value): printed as 'note:', one line each, where a warning says 'warning:'."""


class SystemWarning(UserWarning):
    """Something the master accepts but cannot check (a connection without units)."""


class SystemNote(Note):
    """Something the master did as documented that the user should know of: a scenario's or
    a replaced component's value for a variable the new box does not have, dropped."""


class CycleWarning(UserWarning):
    """A cycle of connections cut where the components happen to be listed: another listing
    would give other results (``cosim.cycles``); ``delay: 1`` on a connection says where."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM, raised by the program's own signal handlers. It ends what runs (a
    run's status 'interrupted', exit 130), also from inside an in-process component's call; a
    component that raises KeyboardInterrupt itself fails instead, like any exception."""


class PeerFailedError(RuntimeError):
    """A peer the run depends on (a Dask scheduler) failed after it was reached; the message
    names it and says what is kept (exit 1, a runtime failure)."""


class RunsFailedError(RuntimeError):
    """Runs of a sweep or a reproduction did not complete; nothing is built from them."""


class OutputsLostError(RuntimeError):
    """The run's summary could not be written (a full disk, a removed folder); the message says
    how the run itself ended and where its results are."""


MAX_REASON = 400  # characters of an exception's message in a one-line reason
MAX_PROBLEMS = 5  # of a list of problems (FMPy's validation) shown in a reason


def reason(exc: BaseException) -> str:
    """An exception's message as a one-line reason, the one rule of the master: its first
    line, or its type's name if it says nothing; a first line that introduces a list (ends in
    ':', as FMPy's "Failed to validate modelDescription.xml:") keeps the list's first
    ``MAX_PROBLEMS`` lines. At most ``MAX_REASON`` characters."""
    lines = [line.strip().removeprefix("- ") for line in str(exc).splitlines() if line.strip()]
    if not lines:
        return type(exc).__name__
    text = lines[0]
    if text.endswith(":") and len(lines) > 1:
        listed = lines[1:1 + MAX_PROBLEMS]
        more = len(lines) - 1 - len(listed)
        text += " " + "; ".join(listed) + (f" (and {more} more)" if more else "")
    return text if len(text) <= MAX_REASON else text[:MAX_REASON - 3] + "..."
_LIMITS = (errno.EMFILE, errno.ENFILE, errno.ENOMEM)


def exhausted(exc: BaseException) -> OSError | None:
    """An OSError for ``exc`` if it says this process ran out of a resource (too many open
    files, out of memory), however a library wrapped it (lxml ends its message with the
    strerror); None for any other failure. Such a failure is the process's, never the input's."""
    if isinstance(exc, OSError):
        return exc if exc.errno in _LIMITS else None
    text = str(exc)
    for number in _LIMITS:
        if text.endswith(os.strerror(number)):
            return OSError(number, os.strerror(number))
    return None


def article(word: str) -> str:
    """'an input', 'a local': the article English wants before a lower-case word."""
    return f"{'an' if word[:1] in 'aeiou' else 'a'} {word}"


def brief(value, limit: int = 60) -> str:
    """A value as a message shows it: its repr, cut to ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class FMIStatusError(RuntimeError):
    """An FMI function returned fmi2Discard, fmi2Error or fmi2Fatal."""

    LABELS = ("ok", "warning", "discard", "error", "fatal", "pending")

    def __init__(self, function: str, status: int) -> None:
        label = self.LABELS[status] if 0 <= status < len(self.LABELS) else "illegal return code"
        super().__init__(f"{function} failed with status {status} ({label}).")
        self.function, self.status = function, status


def suggest(word: str, choices, what: str = "valid") -> str:
    """'; did you mean X?' or the list of valid choices."""
    choices = sorted(choices)
    close = difflib.get_close_matches(word, choices, n=3)
    if close:
        return "; did you mean " + " or ".join(repr(c) for c in close) + "?"
    shown = ", ".join(choices[:12]) + (" ..." if len(choices) > 12 else "")
    return f"; {what}: {shown}"

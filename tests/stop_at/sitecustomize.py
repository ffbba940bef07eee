"""Test instrumentation, never installed: on a child's PYTHONPATH (tests/processes.py), the
child stops itself with SIGSTOP at the audit event that LIDAR_ESC_STOP_AT names, after saying
so on stderr. A test's signal then lands in that very phase, on a slow machine or a fast one.

LIDAR_ESC_STOP_AT is ``event:needle`` or ``event:needle:n``: the n-th (default first) audit
event of that name whose first argument contains ``needle`` (``open:results.csv``,
``import:lidar_esc.cli``). It is read once, at start-up.
"""

import os
import signal
import sys

_event, _, _rest = os.environ.get("LIDAR_ESC_STOP_AT", "").partition(":")
_needle, _, _count = _rest.partition(":")
_left = int(_count or 1)


def _stop_at(event: str, args: tuple) -> None:
    global _left
    if _left <= 0 or event != _event or not args or _needle not in str(args[0]):
        return
    _left -= 1
    if _left == 0:
        sys.stderr.write(f"stop-at: {event} {args[0]}\n")
        sys.stderr.flush()
        os.kill(os.getpid(), signal.SIGSTOP)


if _event:
    sys.addaudithook(_stop_at)

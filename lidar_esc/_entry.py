"""The ``lidar-esc`` console script's entry point. Its first statement makes Ctrl-C and SIGTERM
exit 130 without a traceback, also while the CLI's modules are still being imported; ``main``
hands both back to Python (KeyboardInterrupt) once the CLI's own error boundary is in place."""

import signal
import sys


def _interrupted(signum, frame):
    sys.stderr.write("lidar-esc: interrupted\n")
    raise SystemExit(130)


signal.signal(signal.SIGINT, _interrupted)
signal.signal(signal.SIGTERM, _interrupted)


def main() -> int:
    from lidar_esc.cli import main as cli_main

    signal.signal(signal.SIGINT, signal.default_int_handler)
    return cli_main()

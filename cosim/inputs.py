"""Input signals from a CSV file, fed to unconnected inputs as FMPy feeds them.

The file is the FMI cross-check layout: a header ``time,<name>,...`` and one row per sample,
times non-decreasing. A column names ``instance.variable`` (or, in a system of one component,
just the variable) of an input or tunable parameter that no connection drives. As FMPy's
``Input`` does (fmpy.simulation, 0.3.32):

* a continuous Real is interpolated linearly between samples and held before the first and
  after the last;
* a discrete or tunable variable, an Integer, Enumeration or Boolean keeps the previous
  sample's value;
* a repeated time stamp is an event: before it the earlier row holds, from it the later one.

The values at t0 (before the event at t0, if any) are set in Initialization Mode, and before
every step those at its communication point, after any event there.
"""

from __future__ import annotations

import bisect
import csv
import math
from pathlib import Path

from cosim.errors import ConfigError, brief
from cosim.fmitypes import kind
from cosim.manipulators import Manipulator

MAX_BYTES = 256 << 20  # an input file of a long run at 1 kHz is a few MB
MAX_ROWS = 10_000_000


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9)  # FMPy compares times with math.isclose


class Signal:
    """One column: times, values and whether it is interpolated."""

    def __init__(self, times: list[float], values: list[float], continuous: bool) -> None:
        self.t, self.v, self.continuous = times, values, continuous

    def at(self, time: float, after_event: bool) -> float:
        t, v = self.t, self.v
        if len(t) < 2:
            return v[0]
        i0 = bisect.bisect_left(t, time)
        if i0 == 0:
            return v[0]
        if i0 == len(t):
            return v[-1]
        if not self.continuous:
            i = i0 - 1
            if after_event:
                while i + 1 < len(t) and (t[i + 1] < time or _close(time, t[i + 1])):
                    i += 1
            return v[i]
        if _close(time, t[i0]) and i0 < len(t) - 1 and _close(t[i0], t[i0 + 1]):
            if after_event:
                while i0 < len(t) - 1 and _close(t[i0], t[i0 + 1]):
                    i0 += 1
            return v[i0]
        t0, t1 = t[i0 - 1], t[i0]
        w0 = (t1 - time) / (t1 - t0)
        return w0 * v[i0 - 1] + (1 - w0) * v[i0]


class InputSignals(Manipulator):
    """The columns of an input file, as a manipulator (module docstring)."""

    records = False  # a sample per step is the file itself, not an event

    def __init__(self, path: Path, system) -> None:
        self.path = Path(path)
        header, rows = _read(self.path)
        times = [r[0] for r in rows]
        if any(b < a for a, b in zip(times, times[1:], strict=False)):
            raise ConfigError(f"{path}: the time column must not decrease")
        self.signals: dict[tuple[str, str], tuple[Signal, str]] = {}
        driven = {(c.dst, c.dst_var) for c in system.connections}
        for i, name in enumerate(header[1:], start=1):
            ref = _target(name, system, path)
            if ref in driven:
                raise ConfigError(f"{path}: column {brief(name)}: {ref[0]}.{ref[1]} is driven "
                                  "by a connection; an input takes one source")
            v = system.components[ref[0]].variable(ref[1], f"{path}: column {name}")
            if v.causality != "input" and v.variability != "tunable":
                raise ConfigError(f"{path}: column {brief(name)}: {ref[0]}.{ref[1]} is "
                                  f"{'a ' + v.variability} {v.causality}; an input file feeds "
                                  "inputs and tunable parameters")
            typ = kind(v.type)
            values = [_value(r[i], typ, path, name, n) for n, r in enumerate(rows, start=2)]
            continuous = typ == "Real" and v.variability == "continuous"
            self.signals[ref] = (Signal(times, values, continuous), typ)

    def _values(self, t: float, after_event: bool) -> dict:
        out = {}
        for ref, (signal, typ) in self.signals.items():
            x = signal.at(t, after_event)
            out[ref] = x if typ == "Real" else bool(x) if typ == "Boolean" else int(x)
        return out

    def initial_values(self, t0: float) -> dict:
        """What Initialization Mode sets (FMPy: before an event at t0)."""
        return self._values(t0, after_event=False)

    def before_step(self, t: float, set_values) -> None:
        set_values(self._values(t, after_event=True))


def _target(name: str, system, path: Path) -> tuple[str, str]:
    name = name.strip().strip('"')
    if "." in name and name.split(".", 1)[0] in system.components:
        comp, var = name.split(".", 1)
    elif len(system.components) == 1:
        comp, var = next(iter(system.components)), name
    else:
        raise ConfigError(f"{path}: column {brief(name)} must be 'instance.variable' (the "
                          f"system has {len(system.components)} components)")
    return comp, var


def _value(text: float, typ: str, path: Path, name: str, line: int) -> float:
    if typ == "Integer" and not float(text).is_integer():
        raise ConfigError(f"{path}: line {line}, column {brief(name)}: {text!r} is not a whole "
                          "number, and the variable is an Integer")
    return text


def _read(path: Path) -> tuple[list[str], list[list[float]]]:
    try:
        if path.stat().st_size > MAX_BYTES:
            raise ConfigError(f"{path}: larger than {MAX_BYTES >> 20} MB; an input file is a "
                              "table of samples")
        with path.open(newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            rows = []
            for line, row in enumerate(reader, start=2):
                if len(rows) >= MAX_ROWS:
                    raise ConfigError(f"{path}: more than {MAX_ROWS} rows")
                if not row:
                    continue
                rows.append(_row(row, header, path, line))
    except FileNotFoundError:
        raise ConfigError(f"{path}: input file not found") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    if not header or header[0].strip().strip('"') != "time" or len(header) < 2:
        raise ConfigError(f"{path}: the header must read 'time,<variable>,...'")
    if not rows:
        raise ConfigError(f"{path}: has no samples")
    return header, rows


def _row(row: list[str], header, path: Path, line: int) -> list[float]:
    if header is None or len(row) != len(header):
        raise ConfigError(f"{path}: line {line} has {len(row)} values, the header "
                          f"{len(header or [])}")
    try:
        values = [float(x) for x in row]
    except ValueError:
        raise ConfigError(f"{path}: line {line}: every value must be a number") from None
    if not all(math.isfinite(x) for x in values):
        raise ConfigError(f"{path}: line {line}: values must be finite")
    return values

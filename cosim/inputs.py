"""Input signals from a CSV file, fed to unconnected inputs as FMPy feeds them.

The file is the FMI cross-check layout: a header ``time,<name>,...`` and one row per sample,
times non-decreasing. A column names ``instance.variable`` (or, in a system of one component,
just the variable) of an input or tunable parameter that no connection drives. As FMPy's
``Input`` does (fmpy.simulation, 0.3.32):

* a continuous Real is interpolated linearly between samples and held before the first and
  after the last;
* a discrete or tunable variable, an Integer, Enumeration or Boolean keeps the previous
  sample's value;
* a repeated time stamp is an event: before it the earlier row holds, from it the later one;
  at the first time stamp the first row holds (FMPy's interpolation returns it for any time
  not after it, so an event there takes effect only from the next communication point on);
* a Float32 column is rounded to 32 bits before it is interpolated, as FMPy and fmusim store
  it; an integer column is read exactly (an Int64 beyond 2^53 too) and must fit its type and
  declared range: FMPy would wrap 2^63 - 1 around to -2^63, the master refuses such a file.

The values at t0 are set in Initialization Mode, and before every step those at its
communication point, after any event there. The master's steps are fixed: an event off the
step grid applies at the next communication point, where FMPy and fmusim shorten a step to
reach it (FMUs that can handle a variable step size).
"""

from __future__ import annotations

import array
import bisect
import csv
import math
from pathlib import Path

from cosim.errors import ConfigError, brief
from cosim.fmitypes import kind
from cosim.manipulators import Manipulator
from cosim.values import FLOAT32_MAX, coerce

MAX_BYTES = 256 << 20  # an input file of a long run at 1 kHz is a few MB
MAX_ROWS = 10_000_000
MAX_COLUMNS = 10_000
MAX_VALUES = 20_000_000  # samples in all (rows x columns): about 0.7 GB as Python numbers
MAX_LINE = 4 << 20  # bytes of one line: 10,000 columns of 20-digit numbers fit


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
        times = [float(r[0]) for r in rows]
        if any(b < a for a, b in zip(times, times[1:], strict=False)):
            raise ConfigError(f"{path}: the time column must not decrease")
        self.signals: dict[tuple[str, str], tuple[Signal, str]] = {}
        driven = {(c.dst, c.dst_var) for c in system.connections}
        columns: dict[tuple[str, str], str] = {}
        for i, name in enumerate(header[1:], start=1):
            ref = _target(name, system, path)
            if ref in columns:
                same = "appears twice" if name == columns[ref] else \
                    f"feeds {ref[0]}.{ref[1]}, as column {brief(columns[ref])} does"
                raise ConfigError(f"{path}: column {brief(name)} {same}; one column per "
                                  "variable")
            columns[ref] = name
            if ref in driven:
                raise ConfigError(f"{path}: column {brief(name)}: {ref[0]}.{ref[1]} is driven "
                                  "by a connection; an input takes one source")
            if not system.components[ref[0]].imported:  # its variables are unknown
                system.unchecked.append(f"{path}: column {name}")
                self.signals[ref] = (Signal(times, [float(r[i]) for r in rows], True), "Real")
                continue
            v = system.components[ref[0]].variable(ref[1], f"{path}: column {name}")
            if v.causality != "input" and v.variability != "tunable":
                raise ConfigError(f"{path}: column {brief(name)}: {ref[0]}.{ref[1]} is "
                                  f"{'a ' + v.variability} {v.causality}; an input file feeds "
                                  "inputs and tunable parameters")
            typ = kind(v.type)
            if typ not in ("Real", "Integer", "Boolean"):
                raise ConfigError(f"{path}: column {brief(name)}: {ref[0]}.{ref[1]} is a "
                                  f"{v.type}; an input file's samples are numbers, for Reals, "
                                  "Integers, Enumerations and Booleans")
            values = _column([r[i] for r in rows], v, path, name)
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
    from cosim.names import locate

    name = name.strip().strip('"')
    if "." in name and locate(system, name, str(path))[0] in system.components:
        comp, var = locate(system, name, str(path))  # 'pid.ctrl.u': a subsystem's component
    elif len(system.components) == 1:
        comp, var = next(iter(system.components)), name
    else:
        raise ConfigError(f"{path}: column {brief(name)} must be 'instance.variable' (the "
                          f"system has {len(system.components)} components)")
    return comp, var


def _column(values: list, v, path: Path, name: str) -> list:
    """A column's samples as the variable holds them: a Float32's rounded to 32 bits, as FMPy
    and fmusim store them before interpolating; whole numbers for an Integer. Its least and
    greatest sample must fit the type and the declared min and max (``coerce``), so that no
    value wraps around in the FMU's C type."""
    typ = kind(v.type)
    if typ == "Integer":
        for line, x in enumerate(values, start=2):
            if not float(x).is_integer():
                raise ConfigError(f"{path}: line {line}, column {brief(name)}: {x!r} is not a "
                                  f"whole number, and the variable is an {v.type}")
        values = [int(x) for x in values]
    elif typ == "Real":
        values = [float(x) for x in values]
        if v.type == "Float32":
            values = _float32(values, path, name)
    if typ in ("Integer", "Real"):
        for x in (min(values), max(values)):
            coerce(v, x, f"{path}: line {values.index(x) + 2}, column {brief(name)}")
    return values


def _float32(values: list[float], path: Path, name: str) -> list[float]:
    big = [i for i, x in enumerate(values) if abs(x) > FLOAT32_MAX]
    if big:
        raise ConfigError(f"{path}: line {big[0] + 2}, column {brief(name)}: "
                          f"{values[big[0]]!r} does not fit an FMI Float32")
    return array.array("f", values).tolist()


def _read(path: Path) -> tuple[list[str], list[list[float]]]:
    from cosim.reading import BoundedLines, open_regular

    try:
        with open_regular(path, "input file") as fh:
            lines = BoundedLines(fh, path, MAX_BYTES, MAX_LINE, "input file")
            reader = csv.reader(lines)
            header = next(reader, None)
            _check_header(header, path)
            if header is not None and len(header) > MAX_COLUMNS:
                raise ConfigError(f"{path}: {len(header)} columns, more than {MAX_COLUMNS}")
            rows_at_most = min(MAX_ROWS, MAX_VALUES // max(1, len(header or ())))
            rows = []
            for line, row in enumerate(reader, start=2):
                if len(rows) >= rows_at_most:
                    raise ConfigError(f"{path}: more than {rows_at_most} rows of "
                                      f"{len(header)} columns (at most {MAX_ROWS} rows, "
                                      f"{MAX_VALUES} values); thin the samples")
                if not row:
                    continue
                rows.append(_row(row, header, path, line))
    except csv.Error as exc:
        raise ConfigError(f"{path}: line {reader.line_num}: not CSV ({exc})") from None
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


def _check_header(header: list[str] | None, path: Path) -> None:
    """What a header says about a file of another layout: a byte-order mark, another
    delimiter (the FMI cross-check layout is comma-separated)."""
    if not header:
        return
    if header[0].startswith("\ufeff"):
        raise ConfigError(f"{path}: starts with a byte-order mark (U+FEFF, as some spreadsheet "
                          "programs write); save it as UTF-8 without one")
    for sep, name in ((";", "semicolons"), ("\t", "tabs"), ("|", "'|'")):
        if len(header) == 1 and sep in header[0]:
            raise ConfigError(f"{path}: its header {brief(header[0])} is separated by {name}; an "
                              "input file is comma-separated: time,<variable>,...")


def _number(text: str) -> float | int:
    """A sample as a float, or as the exact int it spells beyond a float's 53 bits (an Int64
    or UInt64 such as 9223372036854775807)."""
    x = float(text)
    if abs(x) >= 2.0**53:
        try:
            return int(text)
        except ValueError:
            pass
    return x


def _row(row: list[str], header, path: Path, line: int) -> list[float | int]:
    if header is None or len(row) != len(header):
        raise ConfigError(f"{path}: line {line} has {len(row)} values, the header "
                          f"{len(header or [])}")
    try:
        values = [_number(x) for x in row]
    except ValueError:
        raise ConfigError(f"{path}: line {line}: every value must be a number") from None
    if not all(math.isfinite(x) for x in values):
        raise ConfigError(f"{path}: line {line}: values must be finite")
    return values

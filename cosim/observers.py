"""Observers: they see the columns once, then every recorded row, then the end of the run.

Subclass ``Observer`` and override what you need; an execution calls ``start`` before the first
row, ``row`` for each recorded row, ``flush`` before a checkpoint is written, ``state_restored``
after a checkpoint was loaded (the rows before it are already recorded) and ``finish`` at the
end, however the run ended. ``checkpoint_data`` is saved with each checkpoint.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import os
import sys
import time
from pathlib import Path

import numpy as np


def _cell(value) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value)  # shortest round-trip form: nothing is lost
    return str(value)


class Observer:
    """The observer interface, with do-nothing defaults."""

    def start(self, columns: list[str], n_steps: int) -> None:
        """``columns`` are 'instance.variable' names (time comes first in every row)."""

    def row(self, row: list) -> None:
        """One recorded row: time, then the columns' values."""

    def flush(self) -> None:
        """Make what was observed so far durable (a checkpoint is about to be written)."""

    def checkpoint_data(self) -> dict:
        """JSON data the checkpoint keeps about this observer's files (after ``flush``)."""
        return {}

    def state_restored(self, k_next: int, rows: int) -> None:
        """The run continues from a checkpoint at step ``k_next`` after ``rows`` rows."""

    def finish(self) -> None:
        """The run ended (completed, failed or interrupted)."""


class _Digesting:
    """A text file that also feeds what it writes to a sha256 (the checkpoint's digest of the
    rows written so far)."""

    def __init__(self, fh, digest) -> None:
        self.fh, self.digest = fh, digest

    def write(self, text: str) -> int:
        self.digest.update(text.encode())
        return self.fh.write(text)


def read_records(fh, count: int) -> list[bytes]:
    """The first ``count`` CSV records of a binary file, each with its "\\n": a record ends
    at a newline outside quotes (csv doubles a quote inside a quoted field), so a String value
    holding a newline stays inside its row."""
    records: list[bytes] = []
    while len(records) < count:
        line = fh.readline()
        if not line:
            break
        while line.count(b'"') % 2:  # inside a quoted field: the record goes on
            more = fh.readline()
            if not more:
                break
            line += more
        records.append(line)
    return records


class CSVWriter(Observer):
    """Streams rows to results.csv as they come, flushing every ``flush_every`` rows. The file
    is created (``O_EXCL``) or reopened in the run's folder (a ``cosim.safefs.Folder``).

    If a write fails (a full disk) the file is cut back to its last whole row before the error
    goes on, so results.csv always ends on a complete row.
    """

    def __init__(self, folder=None, name: str = "results.csv", flush_every: int = 200,
                 keep_rows: int | None = None) -> None:
        """``keep_rows``: resume an earlier file, keeping its header and that many rows.
        ``folder`` may be bound later (``bind``), once the run has claimed it."""
        self.folder, self.name = folder, name
        self.flush_every, self.keep_rows = flush_every, keep_rows
        self._fh = None
        self._n = 0
        self._digest = hashlib.sha256()

    def bind(self, folder) -> None:
        self.folder = folder

    @property
    def path(self):
        return self.folder.path / self.name

    def start(self, columns: list[str], n_steps: int) -> None:
        if self.keep_rows is not None:
            # Records end at "\n" (as the checkpoint's digest reads them); cut in place, so
            # a kill here loses no kept row.
            with self.folder.open_file(self.name, "rb") as fh:
                kept = b"".join(read_records(fh, 1 + self.keep_rows))
            self.folder.truncate(self.name, len(kept))
            self._digest.update(kept)
            self._n = self.keep_rows
            self._attach(self.folder.open_file(self.name, "a"))
            return
        self._attach(self.folder.create(self.name))
        self._guarded(self._writer.writerow, ["time", *columns])

    def _attach(self, fh) -> None:
        self._fh = fh
        self._writer = csv.writer(_Digesting(self._fh, self._digest), lineterminator="\n")

    def _guarded(self, fn, *args) -> None:
        try:
            fn(*args)
        except OSError as exc:
            self._trim()
            if exc.filename:
                raise
            raise OSError(exc.errno, exc.strerror, str(self.path)) from exc

    def _trim(self) -> None:
        """Close the file and cut it after its last newline."""
        fh, self._fh = self._fh, None
        if fh is not None:
            with contextlib.suppress(OSError):
                fh.close()  # flushing again may fail again; the cut below is what counts
        with contextlib.suppress(OSError), self.folder.open_file(self.name, "r+b") as raw:
            data = raw.read()
            raw.truncate(data.rfind(b"\n") + 1)

    def flush(self) -> None:
        """The rows so far on disk (a checkpoint that names them is written next)."""
        if self._fh is not None:
            self._guarded(self._fh.flush)
            self._guarded(os.fsync, self._fh.fileno())

    def checkpoint_data(self) -> dict:
        return {self.name: {"rows": self._n, "sha256": self._digest.hexdigest()}}

    def row(self, row: list) -> None:
        # The master's rows hold floats, ints (FMI Booleans are 0/1) and str: csv writes those
        # exactly (repr for floats); only Python bools need translating.
        if bool in map(type, row):  # any(type(v) is bool ...), in one C loop
            row = [_cell(v) for v in row]
        self._guarded(self._writer.writerow, row)
        self._n += 1
        if self._n % self.flush_every == 0:
            self._guarded(self._fh.flush)

    def finish(self) -> None:
        if self._fh is not None:
            self._guarded(self._fh.close)
            self._fh = None


def _number(value) -> float:
    """A recorded value as a float: a Boolean 0/1, a String NaN."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return float("nan")
    return float(value)


class Collector(Observer):
    """Keeps the rows in memory (``simulate``'s results): float64 blocks of ``BLOCK`` rows, 8
    bytes a value (a String value is NaN)."""

    BLOCK = 4096

    def __init__(self) -> None:
        self.columns: list[str] = []
        self.clear()

    def clear(self) -> None:
        self._blocks: list[np.ndarray] = []
        self._fill = 0

    def start(self, columns: list[str], n_steps: int) -> None:
        self.columns = ["time", *columns]
        self.clear()

    def __len__(self) -> int:
        return (len(self._blocks) - 1) * self.BLOCK + self._fill if self._blocks else 0

    def row(self, row: list) -> None:
        if not self._blocks or self._fill == self.BLOCK:
            self._blocks.append(np.empty((self.BLOCK, len(self.columns))))
            self._fill = 0
        try:
            self._blocks[-1][self._fill] = row
        except (TypeError, ValueError):  # a String value
            self._blocks[-1][self._fill] = [_number(v) for v in row]
        self._fill += 1

    @property
    def rows(self) -> list[list[float]]:
        """The rows as lists (for small runs and tests; ``arrays`` is the cheap view)."""
        data = self._data()
        return data.tolist()

    def _data(self) -> np.ndarray:
        tail = [self._blocks[-1][: self._fill]] if self._blocks else []
        return np.concatenate([np.zeros((0, len(self.columns))), *self._blocks[:-1], *tail])

    def arrays(self) -> dict[str, np.ndarray]:
        data = self._data()
        return {c: data[:, i] for i, c in enumerate(self.columns)}


class ResultsTable:
    """A results CSV read back as it was written, a few columns at a time and streaming: what a
    metrics plug-in reads after the run (``cosim.plugins``), in memory that does not grow with
    the run's length. Each ``blocks(names)`` is a new pass over the file."""

    BLOCK = 4096  # rows a block holds

    def __init__(self, path: Path, opener=None) -> None:
        """``opener()``, if given, opens the file for reading (a run's opens it in its locked
        folder, never through a link); else ``path`` is opened."""
        self.path = Path(path)
        self._opener = opener
        with self._open() as fh:
            self.columns: list[str] = next(csv.reader(fh), [])
        self._n: int | None = None

    def _open(self):
        return self._opener() if self._opener else self.path.open(newline="")

    def __len__(self) -> int:
        """The number of rows (not counting the header)."""
        if self._n is None:
            with self._open() as fh:
                lines = sum(block.count("\n") for block in iter(lambda: fh.read(1 << 20), ""))
            self._n = max(lines - 1, 0)
        return self._n

    def blocks(self, names: list[str]):
        """The columns ``names`` (floats, as ``Collector.arrays`` gives them), in order, as
        float arrays of up to ``BLOCK`` rows by ``len(names)``; a missing column raises
        KeyError. A row beyond the counted ones (the file grew) is left out."""
        index = [self.columns.index(n) if n in self.columns else _missing(n) for n in names]
        width, left = len(self.columns), len(self)
        block, k = np.empty((min(self.BLOCK, left), len(names))), 0
        with self._open() as fh:
            reader = csv.reader(fh)
            next(reader, None)
            for row in reader:
                if left == 0:
                    break
                if len(row) == width:
                    block[k] = [float(row[i]) for i in index]
                    k, left = k + 1, left - 1
                    if k == len(block):
                        yield block
                        block, k = np.empty((min(self.BLOCK, left), len(names))), 0
        if k:
            yield block[:k]


class ColumnsTable:
    """Columns in memory ({'time' or 'instance.variable': array}) read as a ``ResultsTable``
    is: what takes a run's results file takes them too (``lidar-esc plot``, tests)."""

    def __init__(self, columns: dict[str, np.ndarray]) -> None:
        self._data = columns
        self.columns = list(columns)

    def __len__(self) -> int:
        return len(next(iter(self._data.values()))) if self._data else 0

    def blocks(self, names: list[str]):
        """As ``ResultsTable.blocks``."""
        cols = [np.asarray(self._data[n], dtype=float) if n in self._data else _missing(n)
                for n in names]
        for start in range(0, len(self), ResultsTable.BLOCK):
            yield np.column_stack([c[start:start + ResultsTable.BLOCK] for c in cols])


def _missing(name: str):
    raise KeyError(name)


class ProgressLine:
    """The one progress bar of the master (a run's steps, a sweep's runs): redrawn in place
    on a terminal at most 10 times a second; elsewhere printed every 10 %, or not at all."""

    def __init__(self, total: int, stream=None, print_when_not_tty: bool = True) -> None:
        self.total = max(total, 1)
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.print_when_not_tty = print_when_not_tty
        self.start = time.perf_counter()
        self._last, self._tenth = 0.0, -1

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def show(self, finished: int, text: str) -> None:
        """Draw ``finished`` of ``total`` with ``text`` after the bar."""
        width = 30
        filled = round(width * finished / self.total)
        line = f"[{'#' * filled}{'.' * (width - filled)}] {text}"
        done = finished >= self.total
        if self.tty:
            now = time.perf_counter()
            if now - self._last > 0.1 or done:
                self._last = now
                self.stream.write("\r" + line + ("\n" if done else ""))
                self.stream.flush()
        elif self.print_when_not_tty:
            tenth = 10 * finished // self.total
            if tenth != self._tenth or done:
                self._tenth = tenth
                print(line, file=self.stream, flush=True)


class Progress(Observer):
    """A run's progress on a terminal; silent when stderr is not a terminal."""

    def __init__(self, stream=None) -> None:
        self.stream = stream

    def start(self, columns: list[str], n_steps: int) -> None:
        self.line, self.done = ProgressLine(n_steps, self.stream, print_when_not_tty=False), -1

    def row(self, row: list) -> None:
        self.done += 1
        self.line.show(self.done, f"{self.done / self.line.total:6.1%}  t={row[0]:.1f} s  "
                                  f"{self.line.elapsed():.1f} s wall")

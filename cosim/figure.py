"""Figures without pyplot: a ``matplotlib.figure.Figure`` drawn by the Agg canvas.

A plot written to a file needs no backend choice, no global figure registry and nothing to
close, and pyplot costs most of matplotlib's import time. matplotlib is imported here only when a
figure is made, so a command that plots nothing does not load it."""

from __future__ import annotations


def figure(**kwargs):
    """A new ``matplotlib.figure.Figure`` (``kwargs``: figsize, ...) on an Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def envelope(t, y, buckets: int = 2000):
    """(t, y) thinned for a line plot: in each of ``buckets`` equal runs of samples, the first
    minimum and the first maximum, in time order. A line through them looks like the line
    through every sample at any figure width below ``buckets`` pixels, and the figure then
    holds at most 2 * buckets points whatever the length of the run (a plot's memory is the
    file's read, not its drawing). Shorter series are returned as they are."""
    import numpy as np

    t, y = np.asarray(t), np.asarray(y)
    n = len(y) // buckets
    if n < 2:
        return t, y
    head = y[: n * buckets].reshape(buckets, n)
    base = np.arange(buckets) * n
    lo, hi = base + np.argmin(head, axis=1), base + np.argmax(head, axis=1)
    keep = np.unique(np.concatenate([lo, hi, np.arange(n * buckets, len(y))]))
    return t[keep], y[keep]

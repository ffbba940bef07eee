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

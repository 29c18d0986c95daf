"""A figure drawn again on a released figure of the same layout (biomech.report.figures.release)
is pixel for pixel the figure drawn fresh: nothing of the previous drawing stays."""
from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg

from biomech.report import figures


def _side(seed, cycle=True):
    rng = np.random.default_rng(seed)
    return [{"title": f"panel {i}", "ylabel": "angle [deg]", "x": None if cycle else np.linspace(0.3, 1.1, 101),
             "sides": {"l": {"curves": rng.normal(size=(2, 101)).cumsum(1) * (i + 1), "toe_off": 60.0 if cycle else None},
                       "r": {"curves": rng.normal(size=(3, 101)).cumsum(1)}},
             "band": (np.zeros(101), np.ones(101)) if cycle else None,
             "vlines": [] if cycle else [(0.5, "take-off", "#000000")]} for i in range(5)]


def _time(seed):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 + seed, 300)
    return [{"title": f"reserve {i}", "ylabel": "force [N]", "hlines": [(seed, "limit")], "shade": [(0.2, 0.4)],
             "lines": [{"x": t, "y": rng.normal(size=300).cumsum(), "label": f"line {seed}"}]} for i in range(4)]


def _pixels(fig):
    FigureCanvasAgg(fig)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba()).copy()


def test_a_reused_figure_draws_exactly_like_a_fresh_one():
    figures._POOL.clear()
    for first, second in ((lambda: figures.side_panels(_side(1), title="A", ncols=3),
                           lambda: figures.side_panels(_side(2, cycle=False), title="B", ncols=3)),
                          (lambda: figures.time_panels(_time(1), title="A", legend="panel"),
                           lambda: figures.time_panels(_time(2), title="B", legend="panel"))):
        a = first()
        _pixels(a)
        figures.release(a)
        b = second()
        assert b is a  # the released figure was reused
        reused = _pixels(b)
        figures._POOL.clear()
        fresh = _pixels(second())
        assert reused.shape == fresh.shape and np.array_equal(reused, fresh)
    figures._POOL.clear()

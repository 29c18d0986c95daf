"""Figures of the reports (matplotlib, no pyplot state: every figure is a fresh ``Figure``).

Two layouts cover every plot: :func:`cycle_panels` (curves over 0-100 % of a cycle, mean with
a shaded spread and optional thin individual curves) and :func:`time_panels` (curves over time
with threshold lines, event markers and shaded intervals). A panel is a dict::

    {"title": str, "ylabel": str,
     "lines": [{"label": str, "y": (n,), "x": (n,) (time panels), "spread": (n,) or None,
                "curves": (k, n) or None, "color": str, "style": "-"}],
     "hlines": [(value, label)], "vlines": [(x, label, color)], "shade": [(x0, x1)]}
"""
from __future__ import annotations

import math

import numpy as np

from biomech.report.clinical import SIDE_COLORS, side_name
from biomech.report.cycles import mean_and_spread

try:
    from matplotlib.ticker import MaxNLocator
except ImportError as exc:  # pragma: no cover - the reports are an optional feature
    raise ImportError("biomech's reports draw with matplotlib, which is not installed "
                      "(pip install 'biomech[plot]')") from exc

# formulations in blue / orange / purple: red and green are the lab's left and right
COLORS = {"rigid": "#1f77b4", "fully-activated": "#9467bd", "compliant": "#ff7f0e", "reference": "#333333",
          "active": "#9467bd", "passive": "#8c564b"}
_CYCLE = ["#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f"]
#: font sizes (pt) at the figure's natural size (the HTML shows figures at 96 px per inch)
TICK_PT, LABEL_PT, TITLE_PT, LEGEND_PT = 9, 9.5, 10, 9.5


def color(key: str, i: int = 0) -> str:
    return COLORS.get(key, _CYCLE[i % len(_CYCLE)])


#: figures already drawn, by layout, waiting to be drawn again (:func:`release`): a reused figure
#: keeps its axes and their tick objects, whose creation is a third of a fresh figure's time
_POOL: dict = {}
_POOL_PER_LAYOUT = 2


def release(fig) -> None:
    """Hand back a figure of :func:`_grid` once it is saved: the next figure of the same layout
    reuses it (emptied by :func:`_reset`) instead of building new axes."""
    key = getattr(fig, "_biomech_layout", None)
    if key is not None and len(_POOL.setdefault(key, [])) < _POOL_PER_LAYOUT:
        _POOL[key].append(fig)


def _reset(fig, n: int):
    """Empty a released figure: every artist of its axes and its legends go; the axes, their
    ticks, sizes and margins stay. Returns its first n axes."""
    fig.legends.clear()
    axes = fig.axes
    for ax in axes:
        for artist in [*ax.lines, *ax.collections, *ax.patches, *ax.texts]:
            artist.remove()
        if ax.legend_ is not None:
            ax.legend_.remove()
        ax.set_xlabel("")
        ax.relim()
        ax.set_autoscale_on(True)
    return axes[:n]


def _grid(n: int, ncols: int, panel=(3.4, 2.4), title: str | None = None, legend_rows: int = 1):
    """A figure of n panels in rows of ``ncols``, with fixed margins in inches (no layout
    engine: constrained layout doubles the drawing time of a many-panel figure); a released
    figure of the same layout when there is one."""
    from matplotlib.figure import Figure

    ncols = max(1, min(ncols, n))
    nrows = max(1, math.ceil(n / ncols))
    key = (n, ncols, tuple(panel), bool(title), legend_rows)
    left, right, top, bottom, gap_w, gap_h = 0.8, 0.35, 0.6 if title else 0.35, 0.75 + 0.25 * legend_rows, 0.75, 0.7
    width = panel[0] * ncols
    height = panel[1] * nrows + top + bottom
    pooled = _POOL.get(key)
    if pooled:
        fig = pooled.pop()
        axes = _reset(fig, n)
    else:
        fig = Figure(figsize=(width, height))
        fig._biomech_layout = key
        axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
        ax_w = (width - left - right - gap_w * (ncols - 1)) / ncols
        ax_h = (height - top - bottom - gap_h * (nrows - 1)) / nrows
        fig.subplots_adjust(left=left / width, right=1 - right / width, top=1 - top / height,
                            bottom=bottom / height, wspace=gap_w / ax_w, hspace=gap_h / ax_h)
        for ax in axes[n:]:
            ax.set_visible(False)
        axes = axes[:n]
    if title:
        fig.suptitle(title, fontsize=11.5, y=1 - 0.12 / height, va="top")
    return fig, axes


def _decorate(ax, panel: dict, x_is_cycle: bool) -> None:
    # y given: matplotlib then skips its automatic title placement, which measures every tick
    # label's extent each draw (13 % of a report's drawing time); no panel has ticks on top
    ax.set_title(panel.get("title", ""), fontsize=TITLE_PT, y=1.0)
    ax.set_ylabel(panel.get("ylabel", ""), fontsize=LABEL_PT)
    ax.tick_params(labelsize=TICK_PT)
    for value, label in panel.get("hlines", []):
        ax.axhline(value, color="#999999", lw=0.8, ls=":", label=label)
    for x, label, c in panel.get("vlines", []):
        ax.axvline(x, color=c, lw=0.8, ls="--", label=label)
    for x0, x1 in panel.get("shade", []):
        ax.axvspan(x0, x1, color="#dddddd", alpha=0.5, lw=0)
    if x_is_cycle:
        ax.set_xlim(0, 100)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.yaxis.set_major_locator(MaxNLocator(4))


def cycle_panels(panels: list[dict], *, title: str | None = None, xlabel: str = "cycle [%]", ncols: int = 4,
                 toe_off: float | None = None, x=None):
    """Curves over 0-100 % of a cycle, or over the abscissa ``x`` (n,) when given (time from
    contact, time); ``toe_off`` (% of cycle) is marked in every panel."""
    fig, axes = _grid(len(panels), ncols, title=title)
    x_is_cycle = x is None
    for ax, panel in zip(axes, panels):
        for i, line in enumerate(panel["lines"]):
            y = np.asarray(line["y"], float)
            x = np.linspace(0, 100, y.size) if x_is_cycle else np.asarray(x, float)
            c = line.get("color") or color(line.get("label", ""), i)
            curves = line.get("curves")
            if curves is not None and len(curves) > 1:
                for cv in np.asarray(curves, float):
                    ax.plot(x, cv, color=c, lw=0.4, alpha=0.35)
            spread = line.get("spread")
            if spread is not None and np.any(np.asarray(spread) > 0):
                s = np.asarray(spread, float)
                ax.fill_between(x, y - s, y + s, color=c, alpha=0.18, lw=0)
            ax.plot(x, y, color=c, lw=1.3, ls=line.get("style", "-"), label=line.get("label"))
        if toe_off is not None and np.isfinite(toe_off):
            ax.axvline(toe_off, color="#777777", lw=0.7, ls="--")
        _decorate(ax, panel, x_is_cycle)
    for ax in axes[-min(len(axes), ncols):]:
        ax.set_xlabel(xlabel, fontsize=LABEL_PT)
    _legend(fig, axes)
    return fig


def time_panels(panels: list[dict], *, title: str | None = None, xlabel: str = "time [s]", ncols: int = 3,
                legend: str = "figure"):
    """Curves over time with threshold lines, event markers and shaded intervals; ``legend``
    'figure' (one for all panels) or 'panel' (each panel its own)."""
    fig, axes = _grid(len(panels), ncols, panel=(3.5, 2.4), title=title)
    for ax, panel in zip(axes, panels):
        for i, line in enumerate(panel["lines"]):
            c = line.get("color") or color(line.get("label", ""), i)
            ax.plot(line["x"], line["y"], color=c, lw=1.1, ls=line.get("style", "-"), label=line.get("label"))
        _decorate(ax, panel, False)
    for ax in axes[-min(len(axes), ncols):]:
        ax.set_xlabel(xlabel, fontsize=LABEL_PT)
    if legend == "panel":
        for ax in axes:
            if any(not lab.startswith("_") for lab in ax.get_legend_handles_labels()[1]):
                ax.legend(fontsize=LEGEND_PT, frameon=False, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    else:
        _legend(fig, axes)
    return fig


def _legend(fig, axes) -> None:
    """One legend for the figure, from the labelled lines of all panels (each label once)."""
    seen = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab and not lab.startswith("_") and lab not in seen:
                seen[lab] = h
    if seen:
        fig.legend(list(seen.values()), list(seen.keys()), loc="lower center", ncols=min(len(seen), 6),
                   fontsize=LEGEND_PT, frameon=False, bbox_to_anchor=(0.5, 0.0))


def side_panels(panels: list[dict], *, title: str | None = None, xlabel: str = "gait cycle [%]", ncols: int = 3,
                band_label: str = "normative mean ± 1 SD"):
    """Left and right curves overlaid in the lab colours (red left, green right): every cycle
    thin, the side's mean bold, the side's toe off a vertical line of its colour, and a grey
    band (mean ± SD) when the panel has one. A panel::

        {"title": str, "ylabel": str, "x": (n,) (default 0-100 %),
         "sides": {"l": {"curves": (k, n), "toe_off": x or None, "label": str}, "r": {...}},
         "extra": [{"x", "y", "color", "style", "label", "lw"}],   # further lines (EMG, activations)
         "bars": [{"x0", "x1", "y", "color", "label"}],             # on/off bars (axes fraction y)
         "band": ((n,), (n,)) or None, "vlines": [(x, label, color)]}
    """
    fig, axes = _grid(len(panels), ncols, title=title)
    for ax, panel in zip(axes, panels):
        band = panel.get("band")
        x = panel.get("x")
        for s, entry in panel.get("sides", {}).items():
            curves = np.atleast_2d(np.asarray(entry["curves"], float))
            if curves.size == 0:
                continue
            xs = np.linspace(0, 100, curves.shape[1]) if x is None else np.asarray(x, float)
            c = SIDE_COLORS.get(s, "#333333")
            for cv in curves:
                ax.plot(xs, cv, color=c, lw=0.6, alpha=0.55)
            mean = mean_and_spread(curves)[0]
            ax.plot(xs, mean, color=c, lw=2.0, label=entry.get("label", f"{side_name(s)} (mean)"))
            off = entry.get("toe_off")
            if off is not None and np.isfinite(off):
                ax.axvline(off, color=c, lw=1.0, ls="--", label=f"toe off, {side_name(s)}")
        if band is not None:
            xs = np.linspace(0, 100, len(band[0])) if x is None else np.asarray(x, float)
            m, sd = (np.asarray(b, float) for b in band)
            ax.fill_between(xs, m - sd, m + sd, color="#bbbbbb", alpha=0.45, lw=0, label=band_label, zorder=0)
        for line in panel.get("extra", []):
            ax.plot(line["x"], line["y"], color=line.get("color", "#333333"), lw=line.get("lw", 1.4),
                    ls=line.get("style", "-"), label=line.get("label", "_"))
        for bar in panel.get("bars", []):  # y in axes fraction: the bars never change the data limits
            ax.plot([bar["x0"], bar["x1"]], [bar["y"], bar["y"]], color=bar.get("color", "#333333"), lw=4,
                    solid_capstyle="butt", transform=ax.get_xaxis_transform(), label=bar.get("label", "_"))
        _decorate(ax, panel, x is None)
        if panel.get("zero_line", True):
            ax.axhline(0.0, color="#888888", lw=0.5)
    for ax in axes[-min(len(axes), ncols):]:
        ax.set_xlabel(xlabel, fontsize=LABEL_PT)
    _legend(fig, axes)
    return fig

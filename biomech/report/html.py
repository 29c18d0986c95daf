"""A self-contained HTML document: headings, paragraphs, tables and matplotlib figures embedded
as PNG data URIs. No script, no stylesheet or font from the network: the file opens anywhere."""
from __future__ import annotations

import base64
import html
import io
import json
import math
from pathlib import Path

from biomech.io.atomic import atomic_write
from biomech.report.figures import release

#: resolution of the embedded figures (dots per inch)
FIGURE_DPI = 150
#: CSS pixels per inch of figure: figures show at their natural size (fonts at their point sizes)
_CSS_PX_PER_INCH = 96

_CSS = """
body { font-family: DejaVu Sans, Helvetica, Arial, sans-serif; margin: 2em auto; max-width: 1240px; color: #222;
       line-height: 1.4; padding: 0 1em; }
h1 { font-size: 1.6em; border-bottom: 2px solid #444; padding-bottom: .2em; }
h2 { font-size: 1.3em; margin-top: 1.8em; border-bottom: 1px solid #bbb; }
h3 { font-size: 1.05em; margin-top: 1.2em; }
table { border-collapse: collapse; margin: .6em 0 1em; font-size: .85em; }
th, td { border: 1px solid #ccc; padding: .2em .5em; text-align: right; }
th { background: #f0f0f0; }
td.text, th.text { text-align: left; }
.ok { color: #1a7f37; } .bad { color: #b42318; font-weight: bold; } .note { color: #666; font-size: .9em; }
figure { margin: 1em 0; } figure img { max-width: 100%; height: auto; }
figcaption { font-size: .85em; color: #444; }
pre { background: #f6f6f6; padding: .5em; overflow-x: auto; font-size: .8em; }
"""


def fmt(x, digits: int = 3) -> str:
    """A number for a table: 3 significant digits, '–' for None/NaN, yes/no for booleans."""
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int,)) and not isinstance(x, bool):
        return str(x)
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(v):
        return "–"
    if v == 0:
        return "0"
    if abs(v) >= 1e5 or abs(v) < 1e-3:
        return f"{v:.{digits - 1}e}"
    return f"{v:.{digits}g}" if abs(v) < 10 ** digits else f"{v:.0f}"


def figure_labels(fig) -> dict:
    """What a reader sees of a figure's text: its title, per visible axes its title, x and y labels
    and tick label size (pt), and the figure legend's entries (kept in the HTML for checks)."""
    axes = []
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        ticks = [t.get_fontsize() for t in ax.get_xticklabels() + ax.get_yticklabels()]
        axes.append({"title": ax.get_title(), "x": ax.get_xlabel(), "y": ax.get_ylabel(),
                     "shares_x_label": not ax.get_xlabel(), "tick_pt": min(ticks) if ticks else None})
    legend = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    title = fig._suptitle.get_text() if getattr(fig, "_suptitle", None) is not None else ""
    return {"title": title, "axes": axes, "legend": legend}


class HtmlDocument:
    """Build a report section by section, then :meth:`write` it (one file)."""

    def __init__(self, title: str):
        self.title = title
        self.parts: list[str] = []
        self.n_figures = 0

    def heading(self, text: str, level: int = 2) -> None:
        self.parts.append(f"<h{level}>{html.escape(text)}</h{level}>")

    def paragraph(self, text: str, cls: str = "") -> None:
        c = f' class="{cls}"' if cls else ""
        self.parts.append(f"<p{c}>{html.escape(text)}</p>")

    def verdict(self, text: str, ok: bool | None) -> None:
        cls = "note" if ok is None else ("ok" if ok else "bad")
        self.parts.append(f'<p class="{cls}">{html.escape(text)}</p>')

    def bullets(self, items: list[str], cls: str = "") -> None:
        c = f' class="{cls}"' if cls else ""
        self.parts.append(f"<ul{c}>" + "".join(f"<li>{html.escape(t)}</li>" for t in items) + "</ul>")

    def preformatted(self, text: str) -> None:
        self.parts.append(f"<pre>{html.escape(text)}</pre>")

    def table(self, header: list, rows: list[list], text_columns: int = 1, classes: list[list] | None = None) -> None:
        """A table; the first ``text_columns`` columns are left-aligned text, the rest numbers
        (formatted by :func:`fmt`). ``classes`` gives a CSS class per cell ('ok', 'bad' or '')."""
        out = ["<table><thead><tr>"]
        for j, h in enumerate(header):
            out.append(f'<th class="text">{html.escape(str(h))}</th>' if j < text_columns else
                       f"<th>{html.escape(str(h))}</th>")
        out.append("</tr></thead><tbody>")
        for i, row in enumerate(rows):
            out.append("<tr>")
            for j, cell in enumerate(row):
                cls = []
                if j < text_columns:
                    cls.append("text")
                if classes and classes[i][j]:
                    cls.append(classes[i][j])
                c = f' class="{" ".join(cls)}"' if cls else ""
                text = str(cell) if j < text_columns else fmt(cell)
                out.append(f"<td{c}>{html.escape(text)}</td>")
            out.append("</tr>")
        out.append("</tbody></table>")
        self.parts.append("".join(out))

    def figure(self, fig, caption: str = "") -> None:
        """Embed a matplotlib Figure as a PNG data URI (the figure may be drawn again: a caller
        can reuse it for a figure of the same layout)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # figures.py has checked matplotlib

        FigureCanvasAgg(fig)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=FIGURE_DPI, pil_kwargs={"compress_level": 3})  # 6 (default): 1.5x the time, no smaller
        meta = html.escape(json.dumps(figure_labels(fig)), quote=True)
        width = round(fig.get_figwidth() * _CSS_PX_PER_INCH)
        release(fig)  # the next figure of its layout is drawn on it
        data = base64.b64encode(buf.getvalue()).decode("ascii")
        self.n_figures += 1
        alt = html.escape(caption or f"figure {self.n_figures}")
        self.parts.append(f'<figure><img class="figure" alt="{alt}" style="width:{width}px" data-axes="{meta}" '
                          f'src="data:image/png;base64,{data}"><figcaption>{html.escape(caption)}</figcaption></figure>')

    def render(self) -> str:
        return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                f"<title>{html.escape(self.title)}</title><style>{_CSS}</style></head><body>"
                f"<h1>{html.escape(self.title)}</h1>\n" + "\n".join(self.parts) + "\n</body></html>\n")

    def write(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, self.render())
        return path

"""A small text progress display of a batch: a bar, the counts, and each trial's state.

On a terminal the status line is redrawn in place and every finished trial gets a line of its
own above it; elsewhere (a log file, CI) each change of state is one line. No dependency."""
from __future__ import annotations

import shutil
import sys
import time

#: states a trial goes through
STATES = ("queued", "running", "ok", "partial", "failed", "skipped")
_MARK = {"queued": ".", "running": ">", "ok": "+", "partial": "~", "failed": "x", "skipped": "="}
FINISHED = ("ok", "partial", "failed", "skipped")


class Progress:
    """Track trial states and show them on ``stream`` (default stderr); ``enabled=False``
    tracks silently."""

    def __init__(self, names: list[str], stream=None, enabled: bool = True, width: int = 30):
        self.states = {n: "queued" for n in names}
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.width = width
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.start = time.perf_counter()
        self._last = ""

    @property
    def done(self) -> int:
        return sum(s in FINISHED for s in self.states.values())

    def counts(self) -> dict:
        return {s: sum(v == s for v in self.states.values()) for s in STATES}

    def line(self) -> str:
        n = len(self.states)
        filled = int(round(self.width * self.done / n)) if n else self.width
        c = self.counts()
        parts = [f"[{'#' * filled}{'-' * (self.width - filled)}] {self.done}/{n}",
                 ", ".join(f"{c[s]} {s}" for s in ("ok", "partial", "failed", "skipped", "running") if c[s]),
                 f"{time.perf_counter() - self.start:.0f} s"]
        states = " ".join(f"{name}{_MARK[s]}" for name, s in self.states.items())
        return " | ".join(p for p in parts if p) + " | " + states

    def update(self, name: str, state: str, detail: str = "") -> None:
        if self.states.get(name) == state:
            return
        self.states[name] = state
        if not self.enabled:
            return
        if state in FINISHED:
            msg = f"  {name}: {state}" + (f" ({detail})" if detail else "")
            self.stream.write(("\r\033[K" if self.tty else "") + msg + "\n")
        if self.tty or state in FINISHED:
            self._draw()

    def _draw(self) -> None:
        text = self.line()
        if self.tty:
            cols = shutil.get_terminal_size((120, 20)).columns
            self.stream.write("\r\033[K" + text[: cols - 1])
        elif text != self._last:
            self.stream.write(text + "\n")
        self._last = text
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()

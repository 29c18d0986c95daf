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


class StepProgress:
    """The steps of one long task (an analysis, a report) on ``stream`` (default stderr):
    calling it with a step's name starts that step and closes the previous one. On a terminal
    the current step is redrawn with its running time every 0.5 s (a timer thread), elsewhere
    each finished step is one line ``name: step (1.2 s)``; ``enabled=False`` is silent."""

    def __init__(self, name: str, stream=None, enabled: bool = True):
        import threading

        self.name = name
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.step: str | None = None
        self.t_step = self.t0 = time.perf_counter()
        self.steps: list[tuple[str, float]] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None
        if enabled and self.tty:
            self._thread = threading.Thread(target=self._tick, daemon=True)
            self._thread.start()

    def _tick(self) -> None:
        while not self._stop.wait(0.5):
            with self._lock:
                if self.step is not None:
                    self._write(f"\r\033[K{self.name}: {self.step} ... {time.perf_counter() - self.t_step:.0f} s "
                                f"(total {time.perf_counter() - self.t0:.0f} s)")

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()

    def _finish(self) -> None:
        if self.step is None:
            return
        dt = time.perf_counter() - self.t_step
        self.steps.append((self.step, dt))
        if self.enabled:
            self._write(("\r\033[K" if self.tty else "") + f"{self.name}: {self.step} ({dt:.1f} s)\n")

    def __call__(self, step: str) -> None:
        with self._lock:
            self._finish()
            self.step, self.t_step = step, time.perf_counter()

    def close(self) -> None:
        self._stop.set()
        with self._lock:
            self._finish()
            self.step = None
        if self._thread is not None:
            self._thread.join(timeout=1.0)

"""A small text progress bar on stderr, with no dependencies.

Quiet when the stream is not a terminal (logs, CI, tests capturing stderr) unless forced, so a
bar never ends up inside a one-line error message or a captured log.
"""

from __future__ import annotations

import sys
import time


class Progress:
    """``label [#########...........]  42%  1.3 s`` redrawn in place.

    Call it as evaluate()'s progress callback: ``progress(fraction)`` with fraction in [0, 1],
    or ``progress(done, total)``; an optional ``stage`` keyword (or a string first argument)
    replaces the label's detail. Use as a context manager so the line is finished with a
    newline (only if anything was drawn).

    enabled : None = draw only when ``stream`` is a TTY; True forces drawing; False silences.
    """

    def __init__(self, label="", *, stream=None, enabled=None, width=28, min_interval=0.1):
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.label = label
        self.stage = ""
        self.width = width
        self.min_interval = min_interval
        self.fraction = 0.0
        self._start = time.perf_counter()
        self._last_draw = -1.0
        self._drawn = False

    def __call__(self, done=None, total=None, stage=None):
        if isinstance(done, str):  # progress("rasterising", 0.3) style
            stage, done = done, total
            total = None
        if stage is not None:
            self.stage = str(stage)
        if done is not None:
            fraction = float(done) / float(total) if total else float(done)
            self.fraction = min(max(fraction, 0.0), 1.0)
        self._draw(force=self.fraction >= 1.0)

    def _draw(self, force=False):
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last_draw < self.min_interval:
            return
        self._last_draw = now
        filled = int(round(self.fraction * self.width))
        bar = "#" * filled + "." * (self.width - filled)
        text = " ".join(t for t in (self.label, self.stage) if t)
        self.stream.write(f"\r{text} [{bar}] {self.fraction * 100:3.0f}%  "
                          f"{now - self._start:.1f} s\x1b[K")
        self.stream.flush()
        self._drawn = True

    def close(self):
        """Finish the line (newline) if the bar was drawn."""
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False

    def __enter__(self):
        self._draw(force=True)
        return self

    def __exit__(self, *exc):
        if exc[0] is None and self.fraction < 1.0:
            self.fraction = 1.0
            self._draw(force=True)
        self.close()
        return False

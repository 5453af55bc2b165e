"""A progress line on standard error for anything that runs longer than a few seconds."""

from __future__ import annotations

import sys
import time


class Progress:
    """Reports `label: done/total (pct), eta, extra` after the first two seconds: on a
    terminal, one line rewritten every second; otherwise (a log) a line every ten seconds.
    `done_before` is work done by an earlier process (a resumed run): it counts toward the
    percentage, not toward the rate."""

    def __init__(self, label: str, total: int, enabled: bool = True, stream=None, done_before: int = 0) -> None:
        stream = sys.stderr if stream is None else stream
        self.label, self.total, self.enabled, self.stream = label, total, enabled, stream
        self.done_before = done_before
        self.start = self.last = time.monotonic()
        self.shown = False
        self.tty = stream.isatty()

    def update(self, done: int, extra: str = "") -> None:
        now = time.monotonic()
        if not self.enabled or now - self.start < 2.0 or now - self.last < (1.0 if self.tty else 10.0):
            return
        self.last = now
        rate = (done - self.done_before) / (now - self.start)
        eta = f"{(self.total - done) / rate:.0f} s left" if rate > 0 else "time left unknown"
        extra = f", {extra}" if extra else ""
        line = f"{self.label}: {done}/{self.total} ({100 * done / max(self.total, 1):.0f}%), {eta}{extra}"
        self.stream.write(f"{line}\033[K\r" if self.tty else f"{line}\n")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown and self.tty:
            self.stream.write("\n")
            self.shown = False

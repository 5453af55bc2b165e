"""A progress line on standard error for anything that runs longer than a few seconds."""

from __future__ import annotations

import sys
import time


class Progress:
    """Reports `label: done/total (pct) eta` after the first two seconds: on a terminal,
    one line rewritten every second; otherwise (a log) a line every ten seconds."""

    def __init__(self, label: str, total: int, enabled: bool = True, stream=sys.stderr) -> None:
        self.label, self.total, self.enabled, self.stream = label, total, enabled, stream
        self.start = self.last = time.monotonic()
        self.shown = False

    def update(self, done: int) -> None:
        now = time.monotonic()
        every = 1.0 if self.stream.isatty() else 10.0
        if not self.enabled or now - self.start < 2.0 or now - self.last < every:
            return
        self.last = now
        rate = done / (now - self.start)
        eta = (self.total - done) / rate if rate > 0 else float("inf")
        end = "\r" if self.stream.isatty() else "\n"
        self.stream.write(f"{self.label}: {done}/{self.total} ({100 * done / self.total:.0f}%), {eta:.0f} s left{end}")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown and self.stream.isatty():
            self.stream.write("\n")

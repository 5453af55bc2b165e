"""What a service's main thread waits on: the samples of its hot key expression (actions for
the world, ticks for a worker) and everything else (queries, liveliness).

The hot samples are read by the main thread itself from a zenoh FIFO channel, so that no
Python callback on zenoh's thread hands them over (measured faster in
bench/bench_lockstep.py: a callback takes the interpreter lock from the main thread on
every message).  Everything else is put in a queue by callbacks.  A main thread blocked on
the channel is woken by an empty sample on the hot key, published by a watchdog thread:
at once when a callback put something in the queue, and every `period` seconds while it
stays blocked (so that deadlines and timeouts are seen).  Empty samples on the hot key are
wake-ups and never items, from whoever they come.

    inbox = Inbox(session, hot_key, wake_key, period)
    session.declare_queryable(key, inbox.callback("control"))
    item = inbox.next(due)          # ("hot", sample), (kind, payload), or None at `due`
    inbox.interrupt()               # from a signal handler: next() returns None now
    inbox.close()
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable

HOT = "hot"


class Inbox:
    def __init__(self, session, hot_key: str, wake_key: str, period: float) -> None:
        self.period = period
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._hot = session.declare_subscriber(hot_key)  # a FIFO channel
        self._waker = session.declare_publisher(wake_key)
        self._poke = threading.Event()
        self._blocked_since: float | None = None
        self._interrupted = False
        self._closed = False
        self._watchdog = threading.Thread(target=self._watch, name="inbox-watchdog", daemon=True)
        self._watchdog.start()

    def callback(self, kind: str) -> Callable:
        """A zenoh callback that queues (kind, its argument) and wakes the main thread."""
        def put(payload) -> None:
            self._queue.put((kind, payload))
            self._poke.set()
        return put

    def next(self, due: float | None) -> tuple[str, object] | None:
        """The next item, queued ones first; None once `due` (monotonic time) has passed, or
        after `interrupt`."""
        while True:
            if self._interrupted:
                self._interrupted = False
                return None
            try:
                return self._queue.get_nowait()
            except queue.Empty:
                pass
            if due is not None and time.monotonic() >= due:
                return None
            self._blocked_since = time.monotonic()
            sample = self._hot.recv()
            self._blocked_since = None
            if len(sample.payload):
                return HOT, sample

    def interrupt(self) -> None:
        """Make `next` return None now (safe from a signal handler)."""
        self._interrupted = True
        self._waker.put(b"")

    def _watch(self) -> None:
        while not self._closed:
            poked = self._poke.wait(self.period)
            if self._closed:
                return
            if poked:
                self._poke.clear()
            since = self._blocked_since
            if poked or (since is not None and time.monotonic() - since >= self.period):
                self._waker.put(b"")

    def close(self) -> None:
        self._closed = True
        self._poke.set()
        self._watchdog.join(timeout=2.0)
        self._waker.undeclare()
        self._hot.undeclare()

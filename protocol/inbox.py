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
    item = inbox.next(due)          # ("hot", (key, bytes)), (kind, payload), or None at `due`
    inbox.interrupt()               # from a signal handler: next() returns None now
    inbox.close()

`LinkInbox` is the same with local links (`protocol.local_link`) beside zenoh: hot messages
arrive on Unix sockets as well (as LINKED items: only there may they be bare frames), and the
main thread waits on them with `select`.
"""

from __future__ import annotations

import math
import os
import queue
import select
import socket
import threading
import time
from collections.abc import Callable

from .local_link import Link
from .messages import ProtocolError

HOT = "hot"
LINKED, LINK, REJECTED, CLOSED = "linked", "link", "rejected", "closed"
"""Items of a LinkInbox: a frame of a bound link, (its key, bytes), which may be bare
(protocol.link_frames); a new link's first frame, (Link, bytes); a link closed for what it
sent, (its key, ProtocolError); a bound link the other end closed, its key."""


def _at_once(inbox) -> tuple[bool, object]:
    """What an inbox's `next` returns without waiting: (True, None) after an interrupt, (True,
    the first queued item), or (False, None)."""
    if inbox._interrupted:
        inbox._interrupted = False
        return True, None
    if inbox._queue.qsize():  # one reader (the main thread): what it counts stays there
        return True, inbox._queue.get_nowait()
    return False, None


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
            ready, item = _at_once(self)
            if ready:
                return item
            if due is not None and time.monotonic() >= due:
                return None
            self._blocked_since = time.monotonic()
            sample = self._hot.recv()
            self._blocked_since = None
            if len(sample.payload):
                return HOT, (str(sample.key_expr), sample.payload.to_bytes())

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


class LinkInbox:
    """An inbox whose hot messages come over local links as well as over zenoh.  The main
    thread waits in `select` on the links' sockets, the listening socket (the world's) and a
    pipe; zenoh's samples, hot or not, are queued by callbacks, which write to the pipe to
    wake it.  Interface of `Inbox`, and:

        link = inbox.add(sock, key)     # a connected link; its frames are LINKED items of `key`
        (LINK, (link, frame))           # a link accepted on the listener: its first frame;
        link.key = key                  #   bound, its later frames are (LINKED, (key, frame));
        link.undeclare()                #   or closed
    """

    def __init__(self, session, hot_key: str, listener: socket.socket | None = None,
                 send_timeout: float | None = None) -> None:
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._send_timeout = send_timeout
        self._listener = listener
        self._poll = select.poll()
        self._sources: dict[int, object] = {}  # what a polled descriptor is: None (the pipe), the listener, a Link
        self._wake_read, self._wake_write = os.pipe()
        os.set_blocking(self._wake_read, False)
        os.set_blocking(self._wake_write, False)
        self._watch(self._wake_read, None)
        if listener is not None:
            self._watch(listener.fileno(), listener)
        self._interrupted = False
        self._hot = session.declare_subscriber(hot_key, self._zenoh_hot)

    def callback(self, kind: str) -> Callable:
        def put(payload) -> None:
            self._put((kind, payload))
        return put

    def _zenoh_hot(self, sample) -> None:
        payload = sample.payload.to_bytes()
        if payload:
            self._put((HOT, (str(sample.key_expr), payload)))

    def _put(self, item) -> None:
        self._queue.put(item)
        self._wake()

    def _wake(self) -> None:
        try:
            os.write(self._wake_write, b"x")
        except (BlockingIOError, OSError):  # the pipe is full (it will wake) or closed
            pass

    def add(self, sock: socket.socket, key: str | None) -> Link:
        link = Link(sock, key, self._send_timeout)
        link.on_close = self._forget
        self._watch(link.fileno(), link)
        return link

    def _watch(self, fd: int, source) -> None:
        self._poll.register(fd, select.POLLIN)
        self._sources[fd] = source

    def _forget(self, link: Link) -> None:
        fd = link.fileno()
        if self._sources.get(fd) is link:
            del self._sources[fd]
            self._poll.unregister(fd)

    def next(self, due: float | None) -> tuple[str, object] | None:
        while True:
            ready, item = _at_once(self)
            if ready:
                return item
            timeout = None if due is None else due - time.monotonic()
            if timeout is not None and timeout <= 0:
                return None
            for fd, _ in self._poll.poll(None if timeout is None else max(1, math.ceil(timeout * 1000))):
                if fd in self._sources:  # else forgotten since
                    self._read(self._sources[fd])

    def _read(self, source) -> None:
        if source is None:
            try:
                while os.read(self._wake_read, 4096):
                    pass
            except BlockingIOError:
                pass
        elif source is self._listener:
            try:
                sock, _ = self._listener.accept()
            except OSError:
                return
            self.add(sock, None)
        elif not source.closed:
            self._frames(source)

    def _frames(self, link: Link) -> None:
        frames = link.received()
        if frames is None:
            link.undeclare()
            if link.key is not None:
                self._queue.put((CLOSED, link.key))
            return
        for payload in frames:
            if link.key is not None:
                self._queue.put((LINKED, (link.key, payload)))
            elif not link.greeted:  # an accepted link's first frame: for the service to bind (or close)
                link.greeted = True
                self._queue.put((LINK, (link, payload)))
            else:  # sent before the world's answer to the first: it speaks for no agent
                early = ProtocolError("agent", "a frame on a local link before its `link` was answered")
                self._queue.put((REJECTED, (None, early)))
        if link.junk is not None:
            self._queue.put((REJECTED, (link.key, link.junk)))
            link.undeclare()

    def interrupt(self) -> None:
        self._interrupted = True
        self._wake()

    def close(self) -> None:
        self._hot.undeclare()
        for source in list(self._sources.values()):
            if isinstance(source, Link):
                source.undeclare()
        os.close(self._wake_read)
        os.close(self._wake_write)

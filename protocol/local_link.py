"""The local link: a world and a worker on one machine exchange the agent's hot messages (its
ticks and stops, its actions and leave; ticks and actions as bare frames, protocol.link_frames)
over a Unix socket instead of zenoh.  A message over zenoh wakes about five threads across the two
processes; one over the socket wakes the receiving main thread only (bench/bench_batched.py
measures the difference).  Zenoh still carries everything else: the join, control, policies,
liveliness, metrics and events.

The world listens on a socket in a directory of its own that only its user may open, and
names it in each welcome (`link`).  A worker that can open it sends a `link` message (its
agent id and token) and waits for the world's `done` or `error`; from then on both ends send
its hot messages on the socket, each as a frame: its length (uint32, little-endian), then
its bytes (docs/protocol.md, section 6, "The local link").  A worker that cannot open it
plays over zenoh.
"""

from __future__ import annotations

import os
import shutil
import socket
import struct
import tempfile

from .messages import MAX_MESSAGE_BYTES, ProtocolError

HEADER = struct.Struct("<I")
SOCKET_NAME = "world.sock"
AVAILABLE = hasattr(socket, "AF_UNIX")


def frame(payload: bytes) -> bytes:
    return HEADER.pack(len(payload)) + payload


def listen() -> tuple[socket.socket, str]:
    """A listening socket in a new directory readable by this user only, and its path."""
    directory = tempfile.mkdtemp(prefix="igrl-link-")  # mode 0700
    path = os.path.join(directory, SOCKET_NAME)
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(path)
    listener.listen(64)
    return listener, path


def remove(path: str) -> None:
    """Remove the socket's directory (what `listen` made)."""
    shutil.rmtree(os.path.dirname(path), ignore_errors=True)


class Link:
    """One end of a link: frames out by `put` (the shape of a zenoh publisher, so that the
    world and the worker send the same way over either), frames in by `received`.  A link
    that fails to send goes mute; one that receives junk is closed (the other end sees it
    closed)."""

    def __init__(self, sock: socket.socket, key: str | None = None, send_timeout: float | None = None) -> None:
        self.sock, self.key = sock, key
        """`key`: the key expression its hot messages stand for (None: not yet bound)."""
        sock.settimeout(None)  # blocking, with the timeout the kernel's: no poll before each call
        if send_timeout is not None:
            seconds = int(send_timeout)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDTIMEO,
                            struct.pack("ll", seconds, int((send_timeout - seconds) * 1e6)))
        self.closed = False
        self.mute = False
        """A send failed: it sends nothing more (and is read until the other end closes)."""
        self.greeted = False
        """An accepted link's first frame (its `link` message) was handed over."""
        self.junk: ProtocolError | None = None
        """Why what it received ended (a frame over the limit); None while all is well."""
        self._buffer = bytearray(2 * (HEADER.size + MAX_MESSAGE_BYTES))  # room for a whole frame after a part
        self._view = memoryview(self._buffer)
        self._kept = 0  # bytes of a frame not whole yet, at the buffer's start
        self.on_close = None

    def fileno(self) -> int:
        return self.sock.fileno()

    def put(self, payload: bytes) -> None:
        if self.closed or self.mute:
            return
        try:
            self.sock.sendall(frame(payload))
        except OSError:  # the other end closed, or is stuck past the timeout: a frame may be cut
            self.mute = True  # what it sent before still arrives, its stop included: keep reading

    def received(self) -> list[bytes] | None:
        """The frames that arrived whole (the socket is readable); None at the other end's close.
        A frame over MAX_MESSAGE_BYTES ends them: `junk` is then set, ProtocolError ("oversized")."""
        if self.junk is not None:
            return None
        try:
            size = self.sock.recv_into(self._view[self._kept:])
        except OSError:
            size = 0
        if not size:
            return None
        buffer, end, start = self._buffer, self._kept + size, 0
        frames = []
        while end - start >= HEADER.size:
            (size,) = HEADER.unpack_from(buffer, start)
            if size > MAX_MESSAGE_BYTES:
                self.junk = ProtocolError("oversized", f"a frame of {size} bytes on the local link, more than "
                                                       f"{MAX_MESSAGE_BYTES}")
                break
            if end - start < HEADER.size + size:
                break
            frames.append(bytes(self._view[start + HEADER.size:start + HEADER.size + size]))
            start += HEADER.size + size
        self._kept = end - start
        if self._kept and start:
            buffer[:self._kept] = buffer[start:end]
        return frames

    def undeclare(self) -> None:
        """Close it (what is sent already still arrives)."""
        if self.closed:
            return
        self.closed = True
        if self.on_close is not None:
            self.on_close(self)
        self.sock.close()


def open_link(path: str, hello: bytes, timeout: float) -> tuple[socket.socket | None, bytes]:
    """The worker's side: connect to the world's socket, send `hello` (a `link` message) and
    wait for the world's answer.  (The socket, the answer's bytes), or (None, b"") where the
    socket cannot be opened or nothing came back within `timeout` seconds."""
    if not AVAILABLE or not path:
        return None, b""
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(timeout)
    try:
        sock.connect(path)
        sock.sendall(frame(hello))
        header = _read_exactly(sock, HEADER.size)
        (size,) = HEADER.unpack(header)
        if size > MAX_MESSAGE_BYTES:
            raise OSError("oversized answer")
        return sock, _read_exactly(sock, size)
    except OSError:
        sock.close()
        return None, b""


def _read_exactly(sock: socket.socket, size: int) -> bytes:
    data = bytearray()
    while len(data) < size:
        chunk = sock.recv(size - len(data))
        if not chunk:
            raise OSError("the link closed")
        data += chunk
    return bytes(data)

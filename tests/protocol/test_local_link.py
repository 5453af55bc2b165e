"""protocol/local_link.py and the LinkInbox: frames whole however the bytes arrive, a frame
over the limit refused by its length, what the other end sent before it closed read to the
end even after a send of ours failed, and the hot items of a link in the order sent."""

from __future__ import annotations

import socket
import struct
import threading
import time

from protocol import local_link
from protocol.inbox import CLOSED, LINK, LINKED, REJECTED, LinkInbox
from protocol.messages import MAX_MESSAGE_BYTES
from protocol.session import ANY_LOOPBACK_PORT, open_session


def soon() -> float:
    """A due time for `next`: an item missing makes the test fail, not hang."""
    return time.monotonic() + 10.0


def all_received(link: local_link.Link) -> list[bytes] | None:
    frames: list[bytes] = []
    while (more := link.received()) is not None:
        frames += more
    return frames


def test_frames_come_whole_however_their_bytes_arrive():
    ours, theirs = socket.socketpair()
    link = local_link.Link(ours)
    sent = [b"a", b"", b"b" * 60_000, b"c" * 3]
    data = b"".join(local_link.frame(p) for p in sent)
    for cut in range(0, len(data), 7919):  # in pieces that split headers and bodies
        theirs.sendall(data[cut:cut + 7919])
    theirs.close()
    assert all_received(link) == sent


def test_a_frame_over_the_limit_is_refused_by_its_length():
    ours, theirs = socket.socketpair()
    theirs.sendall(local_link.frame(b"before") + struct.pack("<I", MAX_MESSAGE_BYTES + 1) + b"more")
    link = local_link.Link(ours)
    assert link.received() == [b"before"] and link.junk.kind == "oversized"
    assert link.received() is None  # nothing after the junk
    ours.close()
    theirs.close()
    ours, theirs = socket.socketpair()
    theirs.sendall(local_link.frame(bytes(MAX_MESSAGE_BYTES)))
    theirs.close()
    assert all_received(local_link.Link(ours)) == [bytes(MAX_MESSAGE_BYTES)]


def test_after_a_failed_send_a_link_is_mute_and_still_reads_what_was_sent_before_the_close():
    """A worker stopped for a while answers late: the world detached it, sent its stop and
    closed.  Its answer fails; the stop must still be read."""
    ours, theirs = socket.socketpair()
    link = local_link.Link(ours)
    theirs.sendall(local_link.frame(b"tick") + local_link.frame(b"stop"))
    theirs.close()
    link.put(b"late answer")
    link.put(b"another")
    assert link.mute and not link.closed
    assert all_received(link) == [b"tick", b"stop"]


def test_a_send_to_an_end_that_reads_nothing_gives_up_after_the_send_timeout_and_mutes_the_link():
    """A world's link to a worker stopped past its deadlines (SIGSTOP): once the socket's buffer
    is full, a send waits at most the timeout (the kernel's, SO_SNDTIMEO), then the link is mute."""
    ours, theirs = socket.socketpair()
    link = local_link.Link(ours, send_timeout=0.2)
    started = time.monotonic()

    def fill() -> None:
        while not link.mute and time.monotonic() - started < 30:
            link.put(bytes(60_000))

    sending = threading.Thread(target=fill, daemon=True)  # without the timeout a send blocks for good:
    sending.start()  # the test fails instead of hanging
    sending.join(15)
    assert not sending.is_alive() and link.mute and time.monotonic() - started < 10
    assert not link.closed
    theirs.close()
    ours.close()


def test_a_link_inbox_hands_over_a_new_links_first_frame_then_its_frames_in_order():
    with open_session([ANY_LOOPBACK_PORT], [], secret=None) as session:
        listener, path = local_link.listen()
        inbox = LinkInbox(session, "link-test/hot", listener, send_timeout=1.0)
        try:
            sock, answer = [], []
            def worker():
                s, reply = local_link.open_link(path, b"hello", 5.0)
                sock.append(s)
                answer.append(reply)
            opening = threading.Thread(target=worker)
            opening.start()
            kind, (link, first) = inbox.next(soon())
            assert (kind, first) == (LINK, b"hello")
            link.key = "link-test/agent/3"
            link.put(b"welcome aboard")
            opening.join(5)
            assert answer == [b"welcome aboard"]
            ours = sock[0]
            ours.sendall(b"".join(local_link.frame(p) for p in (b"1", b"2", b"3")) + struct.pack("<I", 70_000))
            got = [inbox.next(soon()) for _ in range(4)]
            assert got[:3] == [(LINKED, ("link-test/agent/3", p)) for p in (b"1", b"2", b"3")]
            assert got[3][0] == REJECTED and got[3][1][1].kind == "oversized" and link.closed
            assert ours.recv(1) == b""  # closed for its junk
            ours.close()

            mine, far = socket.socketpair()
            other = inbox.add(mine, "link-test/agent/4")
            far.close()
            assert inbox.next(soon()) == (CLOSED, "link-test/agent/4") and other.closed

            waited: list = []  # with nothing to hand over, `next` returns None once its due time is past
            waiting = threading.Thread(target=lambda: waited.append(inbox.next(time.monotonic() + 0.2)), daemon=True)
            started = time.monotonic()
            waiting.start()
            waiting.join(10)
            assert waited == [None] and 0.2 <= time.monotonic() - started < 5
        finally:
            inbox.close()
            listener.close()
            local_link.remove(path)

"""protocol/inbox.py: a main thread blocked on the hot channel is woken every `period` while
it stays blocked, so that a deadline passes on time with nothing arriving; a queued item
wakes it at once."""

from __future__ import annotations

import threading
import time

from protocol.inbox import Inbox
from protocol.session import ANY_LOOPBACK_PORT, open_session


def test_a_deadline_passes_on_time_with_nothing_arriving_and_a_queued_item_wakes_at_once():
    with open_session([ANY_LOOPBACK_PORT], [], secret=None) as session:
        inbox = Inbox(session, "inbox-test/hot", "inbox-test/hot", period=0.05)
        try:
            got: list = []
            began = time.monotonic()
            waiting = threading.Thread(target=lambda: got.append(inbox.next(began + 0.3)), daemon=True)
            waiting.start()
            waiting.join(3.0)
            if waiting.is_alive():  # never woken: unblock it, then fail
                inbox.interrupt()
                waiting.join(3.0)
                raise AssertionError("the inbox slept through its deadline")
            assert got == [None] and 0.3 <= time.monotonic() - began < 1.0

            queued = inbox.callback("control")
            threading.Timer(0.2, queued, ["a query"]).start()
            began = time.monotonic()
            assert inbox.next(began + 10.0) == ("control", "a query") and time.monotonic() - began < 1.0
        finally:
            inbox.close()

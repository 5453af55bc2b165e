"""Ticks per second of a lockstep multi-process run, beside a bare zenoh fan-out/fan-in of
the same shape measured in the same run; and the resident memory of one worker process.

    python bench/bench_lockstep.py [--workers 2,8,20] [--rounds 3] [--ticks 2000]

igrl: a world service and N agent workers (OLPOMDP, learning), N agents and N/2 cubes on
10x10 (2 cubes for N = 2), random placement, one control `try` of --ticks ticks timed by
the orchestrator.  Bare: the same session settings and receive style (callbacks into a queue
on both sides), one ~50-byte msgpack message to each of N processes per tick and one back
from each, no world logic and no learner.  Rounds of the two alternate; medians are shown.
"""

from __future__ import annotations

import argparse
import json
import queue
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import msgpack  # noqa: E402

from agent_worker.registry import LearnerSpec  # noqa: E402
from orchestrator.launch import Processes  # noqa: E402
from orchestrator.zenoh_runtime import ZenohRuntime  # noqa: E402
from protocol.session import ANY_LOOPBACK_PORT, RELIABLE, free_loopback_endpoint, open_session  # noqa: E402
from world_service.rules import Rules, alternating_colours  # noqa: E402

PEER = "bench.bench_lockstep"


def bare_peer(index: int, endpoint: str) -> None:
    """One bare worker: answer every message with one message, until told to stop."""
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    with open_session([ANY_LOOPBACK_PORT], [endpoint]) as session:
        out = session.declare_publisher(f"bare/{index}/up", congestion_control=RELIABLE)
        sub = session.declare_subscriber(f"bare/{index}/down", inbox.put)
        token = session.liveliness().declare_token(f"bare/{index}/alive")
        packer = msgpack.Packer()
        while True:
            message = msgpack.unpackb(inbox.get().payload.to_bytes())
            if message["t"] < 0:
                break
            out.put(packer.pack({"v": 1, "type": "action", "tick": message["t"], "action": 1}))
        token.undeclare()
        sub.undeclare()


def bare_rate(n: int, ticks: int, log_dir: Path) -> float:
    endpoint = free_loopback_endpoint()
    processes = Processes(log_dir)
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    alive: queue.SimpleQueue = queue.SimpleQueue()
    try:
        with open_session([endpoint]) as session:
            watch = session.liveliness().declare_subscriber("bare/*/alive", alive.put, history=True)
            sub = session.declare_subscriber("bare/*/up", inbox.put)
            for i in range(n):
                processes.start(f"bare-{i}", PEER, ["--peer", str(i), endpoint], {"PYTHONPATH": str(ROOT)})
            for _ in range(n):
                alive.get(timeout=60)
            downs = [session.declare_publisher(f"bare/{i}/down", congestion_control=RELIABLE) for i in range(n)]
            packer = msgpack.Packer()

            def tick(t: int) -> None:
                for down in downs:
                    down.put(packer.pack({"v": 1, "type": "tick", "t": t, "obs": 517, "reward": 0.0, "new": False}))
                for _ in range(n):
                    msgpack.unpackb(inbox.get(timeout=10).payload.to_bytes())

            for t in range(50):  # warm-up
                tick(t)
            start = time.perf_counter()
            for t in range(ticks):
                tick(t)
            rate = ticks / (time.perf_counter() - start)
            for down in downs:
                down.put(packer.pack({"t": -1}))
            processes.wait(processes.alive(), 10)
            sub.undeclare()
            watch.undeclare()
            return rate
    finally:
        processes.close()


def igrl_rate(n: int, ticks: int, run_dir: Path) -> tuple[float, float, float]:
    """Ticks per second of a try, and the resident and peak memory (MB) of worker 0."""
    runtime = ZenohRuntime(f"bench{n}", 1, Rules(), run_dir, free_loopback_endpoint(), checkpoint_every=10**9)
    try:
        runtime.configure(10, 10, alternating_colours(max(2, n // 2)))
        for colour in alternating_colours(n):
            runtime.add_agent(colour, LearnerSpec("olpomdp"))
        runtime.run_try(50, None)  # warm-up
        start = time.perf_counter()
        result = runtime.control("try", timeout=600, ticks=ticks, map=None)
        rate = ticks / (time.perf_counter() - start)
        assert result["missed"] == 0, result
        rss, peak = memory_mb(runtime._workers[0].process.pid)
        return rate, rss, peak
    finally:
        runtime.close()


def memory_mb(pid: int) -> tuple[float, float]:
    status = dict(line.split(":", 1) for line in Path(f"/proc/{pid}/status").read_text().splitlines() if ":" in line)
    return int(status["VmRSS"].split()[0]) / 1024, int(status["VmHWM"].split()[0]) / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", default="2,8,20")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--peer", nargs=2, metavar=("INDEX", "ENDPOINT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.peer:
        bare_peer(int(args.peer[0]), args.peer[1])
        return
    rows = []
    if not args.json:
        print(f"{'workers':>8}{'bare ticks/s':>15}{'igrl ticks/s':>15}{'ratio':>8}{'worker RSS':>12}{'peak':>8}")
    for n in (int(x) for x in args.workers.split(",")):
        bare, real, rss, peak = [], [], [], []
        with tempfile.TemporaryDirectory() as tmp:
            for r in range(args.rounds):
                bare.append(bare_rate(n, args.ticks, Path(tmp) / f"bare{r}"))
                rate, resident, high = igrl_rate(n, args.ticks, Path(tmp) / f"igrl{r}")
                real.append(rate)
                rss.append(resident)
                peak.append(high)
        row = {"workers": n, "bare": round(statistics.median(bare)), "igrl": round(statistics.median(real)),
               "bare_all": [round(x) for x in bare], "igrl_all": [round(x) for x in real],
               "worker_rss_mb": round(statistics.median(rss), 1), "worker_peak_mb": round(max(peak), 1)}
        row["ratio"] = round(row["igrl"] / row["bare"], 2)
        rows.append(row)
        if not args.json:
            print(f"{n:>8}{row['bare']:>15,}{row['igrl']:>15,}{row['ratio']:>8}{row['worker_rss_mb']:>10} MB"
                  f"{row['worker_peak_mb']:>6} MB", flush=True)
    if args.json:
        print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()

"""What a flood of junk costs a run: ticks per second of a multi-process run (a world service of
B worlds and two workers over zenoh on loopback), quiet and while a process of the run (it knows
the run's secret: from outside, zenoh lets nothing in, docs/security.md) sprays junk on the
world's keys at a set rate.

    python bench/bench_flood.py [--rate 10000] [--batch 32] [--rounds 3] [--ticks 3000]

R rounds, each three measures on the same runtime (alternating, so that a noisy neighbour hits
all alike): quiet; with the same junk sent at the same rate to keys no process of the run listens
on (what the sprayer itself costs the machine's two cores); and with the junk at the world.  The
best and the median of each, and the messages the world rejected while flooded.  The junk is
tests/runtime/junk.py's: garbage bytes, wrong versions and types, oversized payloads, wrong
tokens, another agent's id, stale ticks, on the action keys of agents 0..9.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.training import DEFAULT_LEARNER  # noqa: E402
from orchestrator.zenoh_runtime import ZenohRuntime  # noqa: E402
from protocol.session import free_loopback_endpoint  # noqa: E402
from world_service.rules import Rules  # noqa: E402

TRY_TICKS = 1000


def spray(run: str, endpoint: str, rate: float, seconds: float, target: str) -> int:
    """In this process: junk at `rate` messages per second on the world's action keys, or on
    keys of another run (`target` "world" or "elsewhere")."""
    from protocol.keys import Keys
    from protocol.session import ANY_LOOPBACK_PORT, RELIABLE, open_session
    from tests.runtime.junk import payloads

    keys, junk, sent = Keys(run if target == "world" else f"{run}-elsewhere"), payloads(), 0
    with open_session([ANY_LOOPBACK_PORT], [endpoint]) as session:
        publishers = [session.declare_publisher(keys.action(a), congestion_control=RELIABLE) for a in range(10)]
        began = time.monotonic()
        while (elapsed := time.monotonic() - began) < seconds:
            due = int(elapsed * rate)
            while sent < due:
                publishers[sent % len(publishers)].put(junk[sent % len(junk)])
                sent += 1
            time.sleep(0.001)
    return sent


def ticks_per_second(runtime: ZenohRuntime, ticks: int) -> float:
    began = time.perf_counter()
    for _ in range(ticks // TRY_TICKS):
        runtime.run_try(TRY_TICKS, None)
    return ticks // TRY_TICKS * TRY_TICKS / (time.perf_counter() - began)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=10_000, help="junk messages per second")
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--ticks", type=int, default=3000, help="ticks per measure")
    parser.add_argument("--spray", nargs=5, metavar=("RUN", "ENDPOINT", "RATE", "SECONDS", "TARGET"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.spray:
        print(spray(args.spray[0], args.spray[1], float(args.spray[2]), float(args.spray[3]), args.spray[4]))
        return
    runtime = ZenohRuntime("flood", 1, Rules(), Path(tempfile.mkdtemp()), free_loopback_endpoint(), batch=args.batch)
    measures: dict[str, list[float]] = {"quiet": [], "elsewhere": [], "world": []}
    rejected, rates = [], []
    try:
        runtime.configure(8, 8, [0, 1])
        for colour in (0, 1):
            runtime.add_agent(colour, DEFAULT_LEARNER)
        ticks_per_second(runtime, TRY_TICKS)  # warm-up
        for _ in range(args.rounds):
            measures["quiet"].append(ticks_per_second(runtime, args.ticks))
            seconds = 2 * args.ticks / max(measures["quiet"][-1], 1.0) + 5  # outlasts a measure
            for target in ("elsewhere", "world"):
                before = sum(runtime.control("status")["rejections"].values())
                sprayer = subprocess.Popen([sys.executable, __file__, "--spray", "flood", runtime.endpoint,
                                            str(args.rate), str(seconds), target], stdout=subprocess.PIPE, text=True,
                                           cwd=ROOT, env={**os.environ, "IGRL_SECRET": runtime.secret})
                time.sleep(1.0)  # the sprayer connects and gets going
                measures[target].append(ticks_per_second(runtime, args.ticks))
                if target == "world":
                    rejected.append(sum(runtime.control("status")["rejections"].values()) - before)
                sent = int(sprayer.communicate(timeout=seconds + 30)[0].split()[-1])
                rates.append(sent / seconds)
    finally:
        runtime.close()
    print(f"multi-process run, B = {args.batch}, 2 workers, 8x8, 2 cubes: ticks per second "
          f"(higher is better), {args.rounds} rounds of {args.ticks} ticks")
    print(f"{'':44}{'best':>10}{'median':>10}")
    labels = {"quiet": "quiet", "elsewhere": f"junk at {args.rate:,.0f}/s to keys of no one",
              "world": f"junk at {args.rate:,.0f}/s to the world's keys"}
    for name, label in labels.items():
        print(f"{label:44}{max(measures[name]):>10,.0f}{statistics.median(measures[name]):>10,.0f}")
    quiet = statistics.median(measures["quiet"])
    print(f"medians over quiet: {statistics.median(measures['elsewhere']) / quiet:.2f} (the sprayer's own cost), "
          f"{statistics.median(measures['world']) / quiet:.2f} (the junk at the world); sent "
          f"{statistics.median(rates):,.0f} messages/s; the world rejected {statistics.median(rejected):,.0f} "
          "in each flooded measure")

if __name__ == "__main__":
    main()

"""The process runtime against the in-process one, measured in the same run: agent-steps per
second with learning, N worker processes playing B worlds each, and the memory of a worker.

    python bench/bench_batched.py [--workers 2,8,20] [--batches 1,64,256,1024] [--seconds 3]
                                  [--rounds 2] [--params FILE] [--json]

Both runtimes play the same worlds: 10x10, N agents (OLPOMDP, learning, starting from tables
learned in the 2-agent 2-cube curriculum, so that fusions and reward updates happen at the
rate of a real run), N/2 cubes (2 for N = 2), tries of 100 ticks from random placement.
In-process: `InProcessRuntime` in this process, on one core.  Process: a world service of B
worlds and N worker processes over zenoh on loopback (`ZenohRuntime`, as `igrl run --batch
B`), the ticks and actions over the local link (the default), and again over zenoh alone (as
`igrl run --no-local-link`), timed by the orchestrator from the first try's request to the
last one's reply.  Rounds alternate the three; medians are shown, with the ratio of the
medians (the local link's to the in-process rate).  Memory: the resident set
and its peak of worker 0, from /proc.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from bench_engine import TRY_TICKS, learned_tables, runtime_for  # noqa: E402
from bench_lockstep import memory_mb  # noqa: E402

from agent_worker.params import PolicyTables  # noqa: E402
from orchestrator.training import DEFAULT_LEARNER  # noqa: E402
from orchestrator.zenoh_runtime import ZenohRuntime  # noqa: E402
from protocol.session import free_loopback_endpoint  # noqa: E402
from world_service.rules import Rules, alternating_colours  # noqa: E402

SEED = 1


def setting(agents: int, batch: int) -> tuple[int, int, int, int, int]:
    return 10, 10, agents, max(2, agents // 2), batch


def in_process_rate(agents: int, batch: int, tables: PolicyTables, seconds: float) -> float:
    runtime = runtime_for(setting(agents, batch), tables)
    runtime.run_try(5, None)  # warm-up
    ticks, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        runtime.run_try(TRY_TICKS, None)
        ticks += TRY_TICKS
    return ticks * batch * agents / (time.perf_counter() - start)


def process_rate(agents: int, batch: int, tables: PolicyTables, seconds: float, run_dir: Path,
                 local_link: bool = True) -> tuple[float, float, float]:
    """Agent-steps per second over processes, and worker 0's resident and peak memory (MB)."""
    width, height, _, cubes, _ = setting(agents, batch)
    runtime = ZenohRuntime(f"bench{agents}x{batch}", SEED, Rules(), run_dir, free_loopback_endpoint(),
                           checkpoint_every=10**9, batch=batch, local_link=local_link)
    try:
        runtime.configure(width, height, alternating_colours(cubes))
        colours = alternating_colours(agents)
        theta = tables.for_roster(colours, batch)
        for i, colour in enumerate(colours):
            runtime.add_agent(colour, DEFAULT_LEARNER, theta[:, i])
        runtime.run_try(5, None)  # warm-up
        ticks, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            runtime.run_try(TRY_TICKS, None)
            ticks += TRY_TICKS
        rate = ticks * batch * agents / (time.perf_counter() - start)
        missed = runtime.control("status")["missed"]
        if missed:
            raise RuntimeError(f"{missed} deadlines missed: the measure is not of a lockstep run")
        rss, peak = memory_mb(runtime._workers[0].process.pid)
        return rate, rss, peak
    finally:
        runtime.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", default="2,8,20")
    parser.add_argument("--batches", default="1,64,256,1024")
    parser.add_argument("--seconds", type=float, default=3.0, help="measuring time per round and runtime")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--params", help="2a2c tables to start from (default: train them first)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    tables = learned_tables(args.params)
    if not args.json:
        print(f"{'N':>3}{'B':>6}{'in-process /s':>16}{'zenoh only /s':>15}{'processes /s':>15}{'ratio':>7}"
              f"{'worker RSS':>12}{'peak':>9}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for agents in (int(x) for x in args.workers.split(",")):
            for batch in (int(x) for x in args.batches.split(",")):
                local, remote, zenoh_only, rss, peak = [], [], [], [], []
                for r in range(args.rounds):
                    local.append(in_process_rate(agents, batch, tables, args.seconds))
                    rate, resident, high = process_rate(agents, batch, tables, args.seconds,
                                                        Path(tmp) / f"{agents}-{batch}-{r}")
                    remote.append(rate)
                    rss.append(resident)
                    peak.append(high)
                    zenoh_only.append(process_rate(agents, batch, tables, args.seconds,
                                                   Path(tmp) / f"{agents}-{batch}-{r}-zenoh", local_link=False)[0])
                row = {"workers": agents, "batch": batch, "in_process": round(statistics.median(local)),
                       "zenoh_only": round(statistics.median(zenoh_only)),
                       "processes": round(statistics.median(remote)), "in_process_all": [round(x) for x in local],
                       "zenoh_only_all": [round(x) for x in zenoh_only], "processes_all": [round(x) for x in remote],
                       "worker_rss_mb": round(statistics.median(rss), 1), "worker_peak_mb": round(max(peak), 1)}
                row["ratio"] = round(row["processes"] / row["in_process"], 2)
                rows.append(row)
                if not args.json:
                    print(f"{agents:>3}{batch:>6}{row['in_process']:>16,}{row['zenoh_only']:>15,}"
                          f"{row['processes']:>15,}{row['ratio']:>7}"
                          f"{row['worker_rss_mb']:>9} MB{row['worker_peak_mb']:>6} MB", flush=True)
    if args.json:
        print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()

"""The floor under the process runtime's tick: igrl's engine and learners in a world process and N
worker processes over socket pairs, with nothing else (no zenoh, admission, checks or inbox),
played in series (the world waits for every answer, as `igrl run` does) and in two halves
stepped alternately (the world resolves and perceives one half of the worlds while the workers
act on the other: each world's trajectory stays its own).

    python bench/bench_link_floor.py [--workers 2] [--batch 256] [--seconds 3] [--rounds 4] [--params FILE]

Rounds alternate the two; ticks per second, the median and every round.  What the process runtime
could reach with its own layers as thin as these, and what the halves would add to it
(docs/performance.md).  Frames as on the local link (protocol/link_frames.py, framed by protocol/local_link.py).
"""

from __future__ import annotations

import argparse
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "bench")]

from agent_worker import params  # noqa: E402
from agent_worker.registry import make_learner  # noqa: E402
from agent_worker.step import AgentStep  # noqa: E402
from orchestrator.training import DEFAULT_LEARNER  # noqa: E402
from protocol import link_frames, local_link  # noqa: E402
from protocol.seeds import world_seeds  # noqa: E402
from world_service.engine import CubeWorld  # noqa: E402
from world_service.lockstep import Lockstep  # noqa: E402
from world_service.rules import Rules, alternating_colours  # noqa: E402

SEED, TRY_TICKS, STOP = 1, 100, -1


def receive(sock: socket.socket) -> bytes:
    (size,) = local_link.HEADER.unpack(sock.recv(local_link.HEADER.size, socket.MSG_WAITALL))
    return sock.recv(size, socket.MSG_WAITALL)


def send(sock: socket.socket, payload: bytes) -> None:
    sock.sendall(local_link.frame(payload))


def worker(fd: int, agent: int, agents: int, batch: int, parts: int, tables: str) -> None:
    """Play agent `agent` in every world, one learner per part; the part of a frame is its
    tick's parity in two halves (both halves play the same tick numbers, one after the other)."""
    theta = params.load(tables).for_roster(alternating_colours(agents), batch)[:, agent]
    seeds, n = world_seeds(SEED, batch), batch // parts
    steps = [AgentStep(make_learner(DEFAULT_LEARNER, n, seeds[p * n:(p + 1) * n], agent, theta[p * n:(p + 1) * n]))
             for p in range(parts)]
    sock = socket.socket(fileno=fd)
    turn = 0
    while True:
        tick, raw, reward, new_try = link_frames.read_ticks(receive(sock), n)
        if new_try and raw is None:  # the world's stop: a reward-only tick never begins a try
            return
        send(sock, link_frames.actions_frame(tick, steps[turn](raw, reward, new_try, tick)))
        turn = (turn + 1) % parts


def world(agents: int, batch: int, parts: int, seconds: float, tables: str) -> float:
    """Ticks per second (of all the worlds) over `seconds`."""
    seeds, n = world_seeds(SEED, batch), batch // parts
    cores = [Lockstep(CubeWorld(10, 10, seeds[p * n:(p + 1) * n], [], alternating_colours(max(2, agents // 2)),
                                Rules())) for p in range(parts)]
    for core in cores:
        for colour in alternating_colours(agents):
            core.add_agent(colour)
        core.begin_try(None)
    socks, workers = [], []
    for agent in range(agents):
        ours, theirs = socket.socketpair()
        workers.append(subprocess.Popen([sys.executable, __file__, "--worker", str(theirs.fileno()), str(agent),
                                         str(agents), str(batch), str(parts), tables], pass_fds=[theirs.fileno()]))
        theirs.close()
        socks.append(ours)

    def tick(core: Lockstep) -> None:
        raw = core.perceive()
        for a, sock in enumerate(socks):
            send(sock, link_frames.ticks_frame(core.tick, raw[:, a], core.owed(a), core.starts(a)))

    def answers(core: Lockstep) -> None:
        actions = core.no_actions()
        for a, sock in enumerate(socks):
            actions[:, a] = link_frames.read_actions(receive(sock), n)[1]
        core.resolve(actions)
        if core.tick % TRY_TICKS == 0:
            core.begin_try(None)

    try:
        for core in cores:
            tick(core)
        played, started = 0, time.perf_counter()
        while time.perf_counter() - started < seconds:
            for core in cores:  # in halves, the workers act on the other half meanwhile
                answers(core)
                tick(core)
            played += 1
        rate = played / (time.perf_counter() - started)
        for core in cores:
            answers(core)
    finally:
        for sock in socks:
            send(sock, link_frames.ticks_frame(0, None, np.zeros(n), True))
        for process in workers:
            process.wait(30)
    return rate


def main() -> None:
    if sys.argv[1:2] == ["--worker"]:
        fd, agent, agents, batch, parts = (int(v) for v in sys.argv[2:7])
        worker(fd, agent, agents, batch, parts, sys.argv[7])
        return
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--params", help="2a2c tables to start from (default: train them first)")
    args = parser.parse_args()
    if args.batch % 2:
        parser.error("--batch must be even (two halves)")
    tables = args.params
    if tables is None:
        from bench_engine import learned_tables

        tables = str(Path(tempfile.mkdtemp(prefix="igrl-floor-")) / "2a2c.npz")
        params.save(tables, learned_tables(None))
    rates: dict[str, list[float]] = {"in series": [], "in two halves": []}
    for _ in range(args.rounds):
        rates["in series"].append(world(args.workers, args.batch, 1, args.seconds, tables))
        rates["in two halves"].append(world(args.workers, args.batch, 2, args.seconds, tables))
    print(f"N = {args.workers}, B = {args.batch}: ticks per second, median of {args.rounds} rounds (every round)")
    for name, values in rates.items():
        every = ", ".join(f"{v:,.0f}" for v in values)
        print(f"  {name:14s} {statistics.median(values):8,.0f}   ({every})   "
              f"{statistics.median(values) * args.batch * args.workers:12,.0f} agent-steps/s")


if __name__ == "__main__":
    main()

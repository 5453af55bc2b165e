"""An experiment over one process and over several: wall-clock seconds of the same
`igrl experiment` with `--jobs 1` and with `--jobs N`, the speed-up, and whether the numbers
are the same (they must be, bit for bit).

    python bench/bench_sweep.py [--experiment fig2] [--seeds 1-4] [--jobs 2] [--rounds 1] [--json]

Each round runs both, one after the other (alternating which goes first), each as a fresh
`igrl` process into a folder of its own; the median of the rounds is reported.  The default,
fig2 over 4 seeds (8 units of about 5 s each), takes about a minute and a half a round on a
2-core machine.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

IGRL = Path(sys.executable).with_name("igrl")
NUMBERS = ("cells", "points", "rows")


def played(experiment: str, seeds: str, jobs: int, folder: Path) -> tuple[float, dict]:
    """Seconds of one run and its numbers."""
    began = time.perf_counter()
    subprocess.run([str(IGRL), "experiment", experiment, "--seeds", seeds, "--jobs", str(jobs), "--quiet",
                    "--out", str(folder)], check=True, stdout=subprocess.DEVNULL)
    seconds = time.perf_counter() - began
    result = json.loads((folder / "results.json").read_text())
    return seconds, {k: result[k] for k in NUMBERS if k in result}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--experiment", default="fig2")
    parser.add_argument("--seeds", default="1-4")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    times: dict[int, list[float]] = {1: [], args.jobs: []}
    same = True
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            numbers = {}
            for jobs in ((1, args.jobs) if r % 2 == 0 else (args.jobs, 1)):
                seconds, numbers[jobs] = played(args.experiment, args.seeds, jobs, Path(tmp) / f"{r}-{jobs}")
                times[jobs].append(seconds)
            same = same and numbers[1] == numbers[args.jobs]
    one, many = statistics.median(times[1]), statistics.median(times[args.jobs])
    report = {"experiment": args.experiment, "seeds": args.seeds, "rounds": args.rounds,
              "seconds_jobs_1": round(one, 1), f"seconds_jobs_{args.jobs}": round(many, 1),
              "speedup": round(one / many, 2), "same_numbers": same}
    if args.json:
        print(json.dumps(report))
    else:
        print(f"igrl experiment {args.experiment} --seeds {args.seeds}, median of {args.rounds} round(s)")
        print(f"  --jobs 1: {one:.1f} s (baseline)")
        print(f"  --jobs {args.jobs}: {many:.1f} s, {one / many:.2f} x as fast; the same numbers: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())

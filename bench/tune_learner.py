"""How alpha and beta were chosen: a grid search over the paper curriculum.

    python bench/tune_learner.py [--alphas 0.1,0.3,1,3] [--betas 0.5,0.8,0.9,0.95] [--batch 16]

For each (alpha, beta): train 2-agent 2-cube policies through the reconstructed paper
curriculum (60,000 ticks, `batch` independent worlds), then measure them fixed in the
Table 2 setting (10x10, 2 agents, 2 cubes, 100 series of 1000 ticks).  Also reported:
raw learning, the same number of ticks of random placement on 8x8 from scratch.
Prints one JSON line per setting.
"""

from __future__ import annotations

import argparse
import json
import time

from orchestrator.curriculum import load_curriculum, random_placement
from orchestrator.experiments import Population, evaluate, train


def floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--alphas", type=floats, default=floats("0.1,0.3,1,3"))
    parser.add_argument("--betas", type=floats, default=floats("0.5,0.8,0.9,0.95"))
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--raw", action="store_true", help="also learn from scratch on 8x8 for comparison")
    args = parser.parse_args()
    curriculum = load_curriculum("paper")
    table2 = Population(10, 10, 2, 2, batch=100, seed=10_000)
    for alpha in args.alphas:
        for beta in args.betas:
            began = time.perf_counter()
            row = {"alpha": alpha, "beta": beta}
            result = train(curriculum, args.batch, args.seed, alpha, beta, progress=False)
            row["curriculum_10x10"] = evaluate(table2, result.tables, progress=False).as_dict()
            if args.raw:
                raw = random_placement(8, 8, 2, 2, 100, curriculum.total_ticks // 100)
                result = train(raw, args.batch, args.seed, alpha, beta, progress=False)
                row["raw_10x10"] = evaluate(table2, result.tables, progress=False).as_dict()
            row["seconds"] = round(time.perf_counter() - began, 1)
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()

"""The round of small deliberate bugs (tests/mutation/mutants.py), each put in a copy of the tree
in turn, its tests run there, and the file restored; prints what each mutant did and the score.

    python -m tests.mutation.run                  # every mutant, both rounds
    python -m tests.mutation.run --round 2        # one round (1 or 2; default all), its score printed
    python -m tests.mutation.run NAME...          # some of them, by name
    python -m tests.mutation.run --check          # only check that each mutant's text is found once
    python -m tests.mutation.run --wait-for FILE  # run a step only while FILE exists (a shared machine)

The copy is the committed tree (`git archive HEAD`) with its kernels built in place, in a temporary
folder: the working tree is never touched.  Its tests run with the copy first on PYTHONPATH (and so
do the processes they start).  First the tests of every mutant run on the unchanged copy (they must
pass, or a mutant would look caught for nothing); then a mutant is caught when its tests fail
(pytest's status 1 to 3) or run past `--timeout`, and survives when they pass.  Tests that run
past it are killed with every process they started, those in sessions of their own too."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from tests.mutation.mutants import MUTANTS, ROUNDS, Mutant

ROOT = Path(__file__).resolve().parents[2]
PYTEST = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider"]


def wait_while_absent(path: Path | None) -> None:
    while path is not None and not path.exists():
        print(f"waiting for {path} ...", flush=True)
        time.sleep(60)


def copy_tree(into: Path) -> None:
    """The committed tree in `into`, its kernels built in place."""
    archive = subprocess.run(["git", "archive", "HEAD"], cwd=ROOT, check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--inplace"], cwd=into, check=True,
                   capture_output=True)


def environment(tree: Path) -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(tree), os.environ.get("PYTHONPATH", "")])}


def check_imports_from(tree: Path) -> None:
    where = subprocess.run([sys.executable, "-c", "import world_service.engine as e; print(e.__file__)"], cwd=tree,
                           env=environment(tree), check=True, capture_output=True, text=True).stdout.strip()
    if not where.startswith(str(tree)):
        raise SystemExit(f"the copy's tests would import {where}, not the copy's code")


def pytest(tree: Path, tests: Sequence[str], timeout: float) -> tuple[str, str]:
    """('passed' | 'failed' | 'timeout' | 'error', the first failure or the end of the output)."""
    process = subprocess.Popen([*PYTEST, *tests], cwd=tree, env=environment(tree), stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        kill_tree(process.pid)
        process.communicate()
        return "timeout", f"still running after {timeout:g} s"
    lines = out.strip().splitlines()
    failed = [line for line in lines if line.startswith(("FAILED", "ERROR"))]
    detail = failed[0] if failed else (lines[-1] if lines else "")
    if process.returncode == 0:
        return "passed", detail
    detail += "".join(f"\n    {line}" for line in [x for x in lines if x.startswith("E ")][:6])
    return ("failed" if process.returncode in (1, 2, 3) else "error"), detail


def children_of() -> dict[int, list[int]]:
    """Every process's children, from the parent links of /proc/*/stat."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:  # gone meanwhile
            continue
        fields = text[text.rindex(")") + 2:].split()  # after "pid (comm) ": state, ppid, ...
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    return children


def descendants(pid: int) -> set[int]:
    """The processes below `pid`, at every level."""
    children, found, todo = children_of(), set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in found:
                found.add(child)
                todo.append(child)
    return found


def signal_each(pids, sig: int) -> None:
    for pid in pids:
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass


def kill_tree(pid: int) -> None:
    """SIGKILL pytest (`pid`, the leader of its own group), its group and every process below it,
    also those its tests started in sessions of their own (a standalone world service, say): all
    of them are found first, by their parent links, and stopped so that none starts another or is
    orphaned, before any is killed."""
    found: set[int] = set()
    while new := descendants(pid) - found:
        signal_each(new, signal.SIGSTOP)
        found |= new
    signal_each(found, signal.SIGKILL)
    try:
        os.killpg(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    signal_each([pid], signal.SIGKILL)


def distinct(tests: Sequence[str]) -> list[str]:
    """The arguments without node ids of files given whole (pytest would run them twice)."""
    files = {t for t in tests if "::" not in t}
    return list(dict.fromkeys(t for t in tests if "::" not in t or t.split("::")[0] not in files))


def mutate(tree: Path, mutant: Mutant) -> str:
    """Put the mutant in; returns the file's original text."""
    path = tree / mutant.file
    original = path.read_text()
    if original.count(mutant.old) != 1:
        raise SystemExit(f"{mutant.name}: its text occurs {original.count(mutant.old)} times in {mutant.file}")
    path.write_text(original.replace(mutant.old, mutant.new))
    return original


def restore(tree: Path, mutant: Mutant, original: str) -> None:
    path = tree / mutant.file
    path.write_text(original)
    if path.read_text() != original:
        raise SystemExit(f"{mutant.name}: {mutant.file} was not restored")


def score(chosen: list[Mutant], survivors: list[Mutant], minutes: float | None = None) -> str:
    caught = len(chosen) - len(survivors)
    took = "" if minutes is None else f" in {minutes:.0f} min"
    return (f"{caught} of {len(chosen)} mutants caught ({100 * caught / len(chosen):.1f}%){took}; survivors: "
            f"{', '.join(m.name for m in survivors) or 'none'}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.mutation.run", description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help="mutants to run (default: all of the round)")
    parser.add_argument("--round", choices=(*ROUNDS, "all"), default="all",
                        help="the first round, the second, or both (default %(default)s)")
    parser.add_argument("--check", action="store_true", help="only check each mutant's text; run nothing")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds per mutant (default %(default)s)")
    parser.add_argument("--wait-for", type=Path, metavar="FILE", help="run each step only while FILE exists")
    parser.add_argument("--no-baseline", action="store_true", help="skip the run on the unchanged copy")
    args = parser.parse_args(argv)
    if len({m.name for m in MUTANTS}) != len(MUTANTS):
        raise SystemExit("repeated mutant names")
    pool = MUTANTS if args.round == "all" else ROUNDS[args.round]
    known = {m.name: m for m in pool}
    if unknown := [n for n in args.names if n not in known]:
        raise SystemExit(f"unknown mutant names (in round {args.round}): {unknown}")
    chosen = [known[n] for n in args.names] if args.names else list(pool)
    with tempfile.TemporaryDirectory(prefix="igrl-mutants-") as folder:
        tree = Path(folder)
        copy_tree(tree)
        for mutant in chosen:
            restore(tree, mutant, mutate(tree, mutant))
        if args.check:
            print(f"{len(chosen)} mutants, each found once in the committed tree")
            return 0
        check_imports_from(tree)
        if not args.no_baseline:
            wait_while_absent(args.wait_for)
            outcome, detail = pytest(tree, distinct([t for m in chosen for t in m.tests]), 4 * args.timeout)
            if outcome != "passed":
                raise SystemExit(f"the tests fail on the unchanged tree ({outcome}): {detail}")
        survivors, began = [], time.monotonic()
        for i, mutant in enumerate(chosen, 1):
            wait_while_absent(args.wait_for)
            original, started = mutate(tree, mutant), time.monotonic()
            try:
                outcome, detail = pytest(tree, mutant.tests, args.timeout)
            finally:
                restore(tree, mutant, original)
            if outcome == "error":
                raise SystemExit(f"{mutant.name}: pytest could not run its tests: {detail}")
            caught = outcome != "passed"
            if not caught:
                survivors.append(mutant)
            print(f"{i:3d}/{len(chosen)} {'caught  ' if caught else 'SURVIVED'} {mutant.name} ({mutant.file}, "
                  f"{mutant.kind}; {time.monotonic() - started:.0f} s): {detail}", flush=True)
        print(f"\n{score(chosen, survivors, (time.monotonic() - began) / 60)}")
        for number, round_ in ROUNDS.items():
            mine = [m for m in chosen if m in round_]
            if mine and len(mine) != len(chosen):
                print(f"round {number}: {score(mine, [m for m in survivors if m in round_])}")
    return 0 if not survivors else 1


if __name__ == "__main__":
    sys.exit(main())

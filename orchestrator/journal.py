"""A run's journal: one JSON object per line in RUN_DIR/journal.jsonl, appended as things
happen: the run starting, every roster change with its tick (agents attached by the
orchestrator, with where their tables came from, and by hand; agents that left or were
detached), deaths of processes and the rewinds they caused.

    journal = Journal(run_dir / "journal.jsonl")
    journal.write("attached", agent=3, colour=1, tick=4000, by="hand", label="me")
"""

from __future__ import annotations

import json
import time
from pathlib import Path


class Journal:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def write(self, event: str, **fields) -> None:
        line = json.dumps({"event": event, "time": round(time.time(), 3), **fields}, default=str)
        with open(self.path, "a", encoding="utf-8") as out:
            out.write(line + "\n")

    def read(self) -> list[dict]:
        if not self.path.is_file():
            return []
        return [json.loads(line) for line in self.path.read_text(encoding="utf-8").splitlines() if line.strip()]

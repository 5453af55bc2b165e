"""python -m agent_worker: one agent in its own process (the same as `igrl worker`)."""

import sys

from .command import main

if __name__ == "__main__":
    sys.exit(main())

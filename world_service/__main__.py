"""python -m world_service: the world service (the same as `igrl world`)."""

import sys

from .command import main

if __name__ == "__main__":
    sys.exit(main())

"""docs/figures/world.png: the Table 2 setting (10x10, 8 agents, 4 cubes) after 40 ticks of uniform random
play from run seed 1, drawn by the PettingZoo environment's rgb_array renderer (docs/pettingzoo.md).

    .venv/bin/python docs/figures/make_world_png.py            # from the repository's root; needs the pettingzoo extra

The same command writes the same bytes: the play is seeded and the PNG carries no date or version.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from world_service.pettingzoo import parallel_env

OUT = Path(__file__).with_name("world.png")
TICKS = 40


def png(image: np.ndarray) -> bytes:
    """An (height, width, 3) uint8 image as PNG bytes: 8-bit RGB, no filtering."""
    height, width, _ = image.shape

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    rows = b"".join(b"\0" + row.tobytes() for row in np.ascontiguousarray(image, dtype=np.uint8))
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8 bits, RGB, deflate, no filter, no interlace
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows, 9)) + chunk(b"IEND", b"")


def picture() -> np.ndarray:
    """The world after TICKS ticks of random play, 32 pixels a cell."""
    world = parallel_env(width=10, height=10, agents=8, cubes=4, render_mode="rgb_array", cell_pixels=32)
    world.reset(seed=1)
    draws = np.random.default_rng(1)
    for _ in range(TICKS):
        world.step({agent: int(draws.integers(4)) for agent in world.agents})
    return world.render()


def main() -> None:
    OUT.write_bytes(png(picture()))
    print(f"wrote {OUT} ({OUT.stat().st_size:,} bytes)")


if __name__ == "__main__":
    main()

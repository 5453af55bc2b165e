"""A world as a picture: an RGB image of the grid, agents and cubes in their colours, drawn with numpy.

    image = rgb_image(world.snapshot(0), cell=16)   # (height*16, width*16, 3) uint8

Each cell is `cell` x `cell` pixels on a light background with grey grid lines; an agent is a disc
of its colour with a dark outline, a cube a smaller square of its colour with a dark outline.  The
centre pixel of a cell is the colour of what is on it (`BACKGROUND` when it is empty).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from .maps import WorldMap

__all__ = ["rgb_image", "BACKGROUND", "GRID_LINE", "OUTLINE", "COLOURS", "MIN_CELL"]

BACKGROUND = (246, 244, 236)
GRID_LINE = (200, 198, 190)
OUTLINE = (40, 40, 48)
COLOURS = ((240, 196, 25), (45, 105, 215))  # yellow, blue (rules.YELLOW, rules.BLUE)
MIN_CELL = 8  # smaller cells leave no room for an outlined shape
SUPERSAMPLE = 4  # the shapes are drawn at 4x and averaged down: smooth edges
EMPTY, AGENT, CUBE = 0, 1, 3  # sprite index: + colour, as state() codes cells


def rgb_image(world_map: WorldMap, cell: int = 16) -> np.ndarray:
    """The picture of `world_map`, (height * cell, width * cell, 3) uint8."""
    if cell < MIN_CELL:
        raise ValueError(f"cell must be at least {MIN_CELL} pixels, got {cell}")
    codes = np.full((world_map.height, world_map.width), EMPTY, dtype=np.intp)
    for p in world_map.agents:
        codes[p.y, p.x] = AGENT + p.colour
    for p in world_map.cubes:
        codes[p.y, p.x] = CUBE + p.colour
    tiles = _sprites(cell)[codes]  # (height, width, cell, cell, 3)
    image = tiles.transpose(0, 2, 1, 3, 4).reshape(world_map.height * cell, world_map.width * cell, 3)
    image[-1, :] = image[:, -1] = GRID_LINE  # the bottom and right borders; each tile has its top and left
    return image


@lru_cache(maxsize=8)
def _sprites(cell: int) -> np.ndarray:
    """One tile per cell content (empty, yellow agent, blue agent, yellow cube, blue cube): (5, cell, cell, 3)."""
    size = cell * SUPERSAMPLE
    y, x = np.mgrid[0:size, 0:size] + 0.5
    middle = size / 2
    outline = max(SUPERSAMPLE, size // 12)
    distance = np.hypot(y - middle, x - middle)
    radius = size * 0.4
    disc, disc_inside = distance <= radius, distance <= radius - outline
    half = size // 4
    square_distance = np.maximum(np.abs(y - middle), np.abs(x - middle))
    square, square_inside = square_distance <= half, square_distance <= half - outline
    tiles = np.empty((5, size, size, 3))
    tiles[:] = BACKGROUND
    for colour, rgb in enumerate(COLOURS):
        for index, shape, inside in ((AGENT + colour, disc, disc_inside), (CUBE + colour, square, square_inside)):
            tiles[index][shape] = OUTLINE
            tiles[index][inside] = rgb
    small = tiles.reshape(5, cell, SUPERSAMPLE, cell, SUPERSAMPLE, 3).mean(axis=(2, 4))
    sprites = np.rint(small).astype(np.uint8)
    sprites[:, 0, :] = sprites[:, :, 0] = GRID_LINE
    return sprites

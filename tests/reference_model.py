"""A plain, scalar reference model of the cube world's rules (spec sections 2 and 3).

Written for reading, not for speed: one world, dictionaries of objects, one loop per rule.
It is the tests' oracle for the batched engine, and the per-world baseline of bench/.
It shares only the random draws (protocol.draws) and the map format with the product.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from protocol.draws import Stream, key, uniform
from world_service.maps import Placement, WorldMap
from world_service.rules import ACTION_OFFSETS, Rules


def draw(seed: int, *counters: int) -> float:
    return float(uniform(key(seed, *counters))[0])


def draw_key(seed: int, *counters: int) -> int:
    return int(key(seed, *counters)[0])


@dataclass
class Thing:
    x: int
    y: int
    colour: int


@dataclass
class RefWorld:
    width: int
    height: int
    seed: int
    rules: Rules = field(default_factory=Rules)
    agents: dict[int, Thing] = field(default_factory=dict)
    cubes: dict[int, Thing | None] = field(default_factory=dict)
    cube_colours: dict[int, int] = field(default_factory=dict)
    waiting: list[tuple[int, int]] = field(default_factory=list)  # (tick it left, cube id), in leaving order
    tick: int = 0

    @classmethod
    def from_map(cls, m: WorldMap, seed: int, rules: Rules = Rules()) -> RefWorld:
        world = cls(m.width, m.height, seed, rules)
        for i, p in enumerate(m.agents):
            world.agents[i] = Thing(p.x, p.y, p.colour)
        for j, p in enumerate(m.cubes):
            world.cubes[j] = Thing(p.x, p.y, p.colour)
            world.cube_colours[j] = p.colour
        return world

    @classmethod
    def placed_randomly(cls, width: int, height: int, seed: int, tick: int, agent_colours, cube_colours,
                        rules: Rules = Rules()) -> RefWorld:
        """Spec 5's random placement: cubes by id on the m-th empty inner cell, then agents by
        id on the m-th empty cell (reading order), m = floor(u * empty cells)."""
        world = cls(width, height, seed, rules, tick=tick)
        for j, colour in enumerate(cube_colours):
            world.cube_colours[j] = colour
            x, y = world.pick(Stream.PLACE_CUBE, j, inner_only=True)
            world.cubes[j] = Thing(x, y, colour)
        for i, colour in enumerate(agent_colours):
            x, y = world.pick(Stream.PLACE_AGENT, i, inner_only=False)
            world.agents[i] = Thing(x, y, colour)
        return world

    def add_agent(self, colour: int, agent: int) -> None:
        """Agent `agent` joins on a random empty cell (stream PLACE_AGENT)."""
        x, y = self.pick(Stream.PLACE_AGENT, agent, inner_only=False)
        self.agents[agent] = Thing(x, y, colour)

    def pick(self, stream: Stream, counter: int, inner_only: bool) -> tuple[int, int]:
        empty = [(x, y) for y in range(self.height) for x in range(self.width)
                 if (self.is_inner(x, y) or not inner_only) and self.object_at(x, y) is None]
        return empty[int(draw(self.seed, stream, self.tick, counter) * len(empty))]

    def snapshot(self) -> WorldMap:
        return WorldMap(
            self.width,
            self.height,
            tuple(Placement(a.x, a.y, a.colour) for _, a in sorted(self.agents.items())),
            tuple(Placement(c.x, c.y, c.colour) for _, c in sorted(self.cubes.items()) if c is not None),
        )

    # --- geometry
    def inside(self, x: int, y: int) -> bool:
        return 0 <= x < self.width and 0 <= y < self.height

    def is_inner(self, x: int, y: int) -> bool:
        return 0 < x < self.width - 1 and 0 < y < self.height - 1

    def object_at(self, x: int, y: int) -> tuple[str, int] | None:
        for i, a in self.agents.items():
            if (a.x, a.y) == (x, y):
                return ("agent", i)
        for j, c in self.cubes.items():
            if c is not None and (c.x, c.y) == (x, y):
                return ("cube", j)
        return None

    def thing(self, obj: tuple[str, int]) -> Thing:
        kind, i = obj
        return self.agents[i] if kind == "agent" else self.cubes[i]

    # --- one tick
    def step(self, actions: dict[int, int]) -> dict[int, float]:
        rewards = {i: 0.0 for i in self.agents}
        fused = self.fuse(actions, rewards)
        self.move(actions, fused)
        self.respawn()
        self.tick += 1
        return rewards

    def fusion_candidates(self, actions: dict[int, int]) -> list[tuple[int, int, int, int]]:
        """(a1, c1, c2, a2) with a1 the west or north agent."""
        found = []
        for a1, agent in self.agents.items():
            d = actions[a1]
            if d not in (1, 2):  # E or S: each candidate seen once, from its west/north end
                continue
            dx, dy = ACTION_OFFSETS[d]
            line = [self.object_at(agent.x + k * dx, agent.y + k * dy) for k in (1, 2, 3)]
            if None in line or [o[0] for o in line] != ["cube", "cube", "agent"]:
                continue
            c1, c2, a2 = line[0][1], line[1][1], line[2][1]
            if self.cube_colours[c1] == self.cube_colours[c2]:
                continue
            if actions[a2] != (d + 2) % 4:
                continue
            if self.rules.fusion_needs_both_agent_colours and self.agents[a2].colour == agent.colour:
                continue
            found.append((a1, c1, c2, a2))
        return found

    def fuse(self, actions, rewards) -> set[int]:
        candidates = self.fusion_candidates(actions)
        candidates.sort(key=lambda c: draw_key(self.seed, Stream.FUSION_ORDER, self.tick, c[0]))
        used_cubes: set[int] = set()
        fused: set[int] = set()
        for a1, c1, c2, a2 in candidates:
            if c1 in used_cubes or c2 in used_cubes or a1 in fused or a2 in fused:
                continue
            used_cubes |= {c1, c2}
            fused |= {a1, a2}
            rewards[a1] += self.rules.fusion_reward
            rewards[a2] += self.rules.fusion_reward
            for c in (c1, c2):
                self.cubes[c] = None
                self.waiting.append((self.tick, c))
        return fused

    def move(self, actions, fused) -> None:
        order = sorted(self.agents, key=lambda i: draw_key(self.seed, Stream.MOVE_ORDER, self.tick, i))
        for i in order:
            if i in fused or actions[i] == -1:  # -1: the agent does not act this tick
                continue
            me = self.agents[i]
            dx, dy = ACTION_OFFSETS[actions[i]]
            run = []
            x, y = me.x + dx, me.y + dy
            while self.inside(x, y) and self.object_at(x, y) is not None:
                run.append(self.object_at(x, y))
                x, y = x + dx, y + dy
            if not self.inside(x, y):
                continue
            if any(kind == "cube" and not self.is_inner(self.thing((kind, j)).x + dx, self.thing((kind, j)).y + dy)
                   for kind, j in run):
                continue
            for obj in run:
                t = self.thing(obj)
                t.x, t.y = t.x + dx, t.y + dy
            me.x, me.y = me.x + dx, me.y + dy

    def respawn(self) -> None:
        still_waiting = []
        for left, c in self.waiting:
            if left + self.rules.respawn_delay > self.tick:
                still_waiting.append((left, c))
                continue
            empty = [(x, y) for y in range(self.height) for x in range(self.width)
                     if self.is_inner(x, y) and self.object_at(x, y) is None]
            if not empty:
                still_waiting.append((left, c))
                continue
            x, y = empty[int(draw(self.seed, Stream.RESPAWN, self.tick, c) * len(empty))]
            self.cubes[c] = Thing(x, y, self.cube_colours[c])
        self.waiting = still_waiting

    # --- perception
    def perceive(self, i: int) -> dict[str, int]:
        me = self.agents[i]

        def nearest(things):
            best = None
            for _, t in sorted(things.items()):
                d2 = (t.x - me.x) ** 2 + (t.y - me.y) ** 2
                if best is None or d2 < best[0]:
                    best = (d2, t)
            return None if best is None else best[1]

        other = nearest({j: a for j, a in self.agents.items() if a.colour != me.colour})
        if other is None:
            oa = 0
        else:
            dx, dy = other.x - me.x, other.y - me.y
            if abs(dx) > abs(dy):
                oa = 1 if dx > 0 else 3
            elif abs(dy) > abs(dx):
                oa = 2 if dy > 0 else 0
            else:
                oa = {(1, -1): 0, (1, 1): 1, (-1, 1): 2, (-1, -1): 3}[(dx // abs(dx), dy // abs(dy))]
        result = {"oa": oa}
        for colour, name in ((0, "y"), (1, "b")):
            mine = {j: c for j, c in self.cubes.items() if c is not None and c.colour == colour}
            cube = nearest(mine)
            if cube is None:
                result["c" + name] = 0
            else:
                angle = math.degrees(math.atan2(cube.x - me.x, -(cube.y - me.y)))
                result["c" + name] = round(angle / 45.0) % 8
            result["n" + name] = int(any(max(abs(c.x - me.x), abs(c.y - me.y)) == 1 for c in mine.values()))
        return result

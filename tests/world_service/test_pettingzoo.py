"""The cube world under PettingZoo's API: PettingZoo's own checks on both forms, whole-episode
reproducibility with many agents, and tick-for-tick equality with igrl's in-process run."""

import functools
import warnings
from importlib.metadata import version

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from packaging.version import Version  # noqa: E402
from pettingzoo.test import (  # noqa: E402
    api_test,
    parallel_api_test,
    parallel_seed_test,
    render_test,
    seed_test,
    state_test,
)

from agent_worker import symmetry  # noqa: E402
from agent_worker.registry import LearnerSpec, make_learner  # noqa: E402
from agent_worker.step import AgentStep  # noqa: E402
from orchestrator.inprocess import InProcessRuntime  # noqa: E402
from protocol.observations import parts  # noqa: E402
from protocol.seeds import world_seed, world_seeds  # noqa: E402
from world_service.maps import MapError, parse_map, render_map  # noqa: E402
from world_service.pettingzoo import OBSERVATIONS, CubeWorldEnv, env, parallel_env  # noqa: E402
from world_service.picture import BACKGROUND, COLOURS  # noqa: E402
from world_service.rules import Rules  # noqa: E402

NEAR_FUSION = """
.......
.YybB..
.......
.BbyY..
.......
.......
.......
"""
# Option sets the PettingZoo checks run on: the defaults, each observation, a map, rules options.
CONFIGS = {
    "defaults": {},
    "reduced-8-agents": {"observation": "reduced", "agents": 8, "cubes": 6, "max_ticks": 300},
    "parts-map": {"observation": "parts", "map": NEAR_FUSION, "max_ticks": 300},
    "rules-options": {"width": 6, "height": 5, "agents": 3, "cubes": 4, "max_ticks": 300, "fusion_reward": 1.5,
                      "fusion_needs_both_agent_colours": False, "respawn_delay": 3},
}
configs = pytest.mark.parametrize("config", CONFIGS.values(), ids=CONFIGS.keys())


def no_warnings(check, *args, **kwargs):
    """Run one of PettingZoo's checks; its soft failures are warnings, so none may be raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check(*args, **kwargs)
    messages = [str(w.message) for w in caught]
    # A parts observation can legitimately be all zeros (other agent, both cubes north, none near).
    messages = [m for m in messages if m != "Observation numpy array is all zeros."]
    assert messages == []


def test_the_pettingzoo_release_checks_whole_episodes():
    # Before 1.28, parallel_seed_test's loop stopped after one step (any() of a dict tests its keys).
    assert Version(version("pettingzoo")) >= Version("1.28")
    played = []

    class Counting(CubeWorldEnv):
        def step(self, actions):
            played.append(self.tick)
            return super().step(actions)

    parallel_seed_test(lambda: Counting(max_ticks=120))
    assert len(played) == 2 * 120  # both environments played every tick of the episode


@configs
def test_parallel_api(config):
    no_warnings(parallel_api_test, parallel_env(**config), num_cycles=1000)


@configs
def test_parallel_seed(config):
    no_warnings(parallel_seed_test, functools.partial(parallel_env, **config))


@configs
def test_aec_api(config):
    no_warnings(api_test, env(**config), num_cycles=1000)


@configs
def test_aec_seed(config):
    no_warnings(seed_test, functools.partial(env, **config))


@pytest.mark.parametrize("config", [{}, {"map": NEAR_FUSION}])
def test_render(config, capsys):
    assert "rgb_array" in CubeWorldEnv.metadata["render_modes"]  # so render_test checks the pictures too
    shape = (7 * 16, 7 * 16, 3) if config else (10 * 16, 10 * 16, 3)
    no_warnings(render_test, functools.partial(env, **config), {"rgb_array": lambda image: image.shape == shape})
    assert capsys.readouterr().out.count("\n") >= 5 * 7  # "human" printed five maps


def test_state():
    no_warnings(state_test, env(max_ticks=50), parallel_env(max_ticks=50))


# ----------------------------------------------------------------- the adapter's own behaviour

def play(environment, seed, draws, episodes=1):
    """Every step's five dicts and map of `episodes` full episodes, the first from
    reset(seed=seed), the others from reset(); actions from `draws`."""
    frames = []
    for e in range(episodes):
        observations, infos = environment.reset(seed=seed if e == 0 else None)
        frames.append((observations, infos, environment.render()))
        while environment.agents:
            actions = {a: int(draws.integers(4)) for a in environment.agents}
            frames.append((*environment.step(actions), environment.render()))
    return frames


def same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and np.array_equal(a, b)


def test_a_seed_reproduces_whole_episodes_of_many_agents():
    options = {"agents": 20, "cubes": 10, "max_ticks": 250, "observation": "reduced", "render_mode": "ansi"}
    first = play(parallel_env(**options), 9, np.random.default_rng(5), episodes=2)
    again = play(parallel_env(**options), 9, np.random.default_rng(5), episodes=2)
    assert len(first) == len(again) == 2 * 251
    for t, (one, two) in enumerate(zip(first, again)):
        assert same(one, two), f"step {t}"
    assert sum(sum(step[1].values()) for step in first if len(step) == 6) > 0  # fusions happened
    other = play(parallel_env(**options), 10, np.random.default_rng(5))
    assert other[0][2] != first[0][2]  # another seed, another placement


def test_the_three_observations_encode_the_same_perception():
    options = {"agents": 8, "cubes": 6, "max_ticks": 100, "render_mode": "ansi"}
    runs = {o: play(parallel_env(**options, observation=o), 3, np.random.default_rng(2)) for o in OBSERVATIONS}
    for raw, reduced, fields in zip(runs["raw"], runs["reduced"], runs["parts"]):
        for agent, index in raw[0].items():
            assert np.array_equal(fields[0][agent], parts(index))
            assert (reduced[0][agent], reduced[-2][agent]["turns"]) == symmetry.reduce(index)


def test_episode_k_depends_on_the_run_seed_and_k_only():
    options = {"agents": 6, "cubes": 4, "max_ticks": 30, "render_mode": "ansi"}
    played = parallel_env(**options)
    episodes = [play(played, 4 if k == 0 else None, np.random.default_rng(k)) for k in range(3)]
    assert played.episode == 2 and played.world_seed == world_seed(4, 2)
    skipping = parallel_env(**options)
    skipping.reset(seed=4)
    skipping.reset()  # episode 1, not played
    assert same(play(skipping, None, np.random.default_rng(2)), episodes[2])
    assert same(play(skipping, 4, np.random.default_rng(0)), episodes[0])  # a seeded reset restarts the run
    assert episodes[0][0][2] != episodes[1][0][2] != episodes[2][0][2]


def test_a_never_seeded_environment_plays_run_seed_0():
    unseeded, seeded = parallel_env(render_mode="ansi"), parallel_env(render_mode="ansi")
    assert same(unseeded.reset(), seeded.reset(seed=0)) and unseeded.render() == seeded.render()
    assert same(unseeded.reset(), seeded.reset()) and unseeded.world_seed == world_seed(0, 1)


def test_names_spaces_rewards_and_truncation():
    environment = parallel_env(map=NEAR_FUSION, max_ticks=2, observation="reduced", fusion_reward=2.5)
    assert environment.possible_agents == ["yellow_0", "blue_1", "blue_2", "yellow_3"]
    observations, infos = environment.reset(seed=1)
    assert all(environment.observation_space(a).contains(o) for a, o in observations.items())
    # Each pair pushes its cubes together: E/W, W/E, in world actions.
    out = environment.step({"yellow_0": 1, "blue_1": 3, "blue_2": 1, "yellow_3": 3})
    observations, rewards, terminations, truncations, infos = out
    assert rewards == {a: 2.5 for a in environment.possible_agents}
    assert not any(terminations.values()) and not any(truncations.values())
    assert set(infos["yellow_0"]) == {"turns"}
    out = environment.step(dict.fromkeys(environment.agents, 0))
    assert all(out[3].values()) and environment.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        environment.step({})


def test_render_and_state_are_the_map():
    environment = parallel_env(map=NEAR_FUSION, render_mode="ansi")
    environment.reset(seed=0)
    assert environment.render() == render_map(parse_map(NEAR_FUSION))
    state = environment.state()
    assert environment.state_space.contains(state)
    assert "".join(".YByb"[v] for v in state[1]) == ".YybB.."
    quiet = parallel_env()
    quiet.reset(seed=0)
    with pytest.warns(UserWarning, match="render mode"):
        assert quiet.render() is None


def centre(image, x, y, cell=16):
    """The colour of the centre pixel of cell (x, y)."""
    return tuple(int(v) for v in image[y * cell + cell // 2, x * cell + cell // 2])


def test_rgb_array_is_a_picture_of_the_grid():
    environment = parallel_env(map=NEAR_FUSION, render_mode="rgb_array", cell_pixels=20)
    environment.reset(seed=0)
    image = environment.render()
    assert image.shape == (7 * 20, 7 * 20, 3) and image.dtype == np.uint8
    yellow, blue = COLOURS
    # Row 1 is .YybB..: agents and cubes in their colours, empty cells the background.
    assert [centre(image, x, 1, 20) for x in range(6)] == [BACKGROUND, yellow, yellow, blue, blue, BACKGROUND]
    # An agent is a disc, a cube a smaller square: 5 pixels right of the centre only the agent has colour.
    assert tuple(image[30, 35]) == yellow and tuple(image[30, 55]) == BACKGROUND
    environment.step({"yellow_0": 1, "blue_1": 3, "blue_2": 1, "yellow_3": 3})  # both pairs fuse
    after = environment.render()
    assert after.shape == image.shape and not np.array_equal(after, image)
    assert centre(after, 2, 1, 20) == BACKGROUND  # the fused cubes left (seed 0 puts them back elsewhere)
    smallest = parallel_env(map=NEAR_FUSION, render_mode="rgb_array", cell_pixels=8)  # MIN_CELL: the smallest
    smallest.reset(seed=0)
    tiny = smallest.render()
    assert tiny.shape == (7 * 8, 7 * 8, 3)
    assert [centre(tiny, x, 1, 8) for x in range(6)] == [BACKGROUND, yellow, yellow, blue, blue, BACKGROUND]


def test_rgb_array_frames_follow_the_state_and_keep_their_shape():
    """Every frame of an episode, across resets and respawns, is the same shape (a video's frames),
    and each cell's centre is the colour of what state() has there."""
    environment = parallel_env(agents=6, cubes=4, width=9, height=6, max_ticks=40, respawn_delay=3,
                               render_mode="rgb_array")
    assert environment.metadata["render_fps"] > 0  # what video recorders read
    draws = np.random.default_rng(1)
    expected = [BACKGROUND, *COLOURS, *COLOURS]  # state codes 0 empty, 1/2 agents, 3/4 cubes
    frames = []
    for seed in (5, None):
        environment.reset(seed=seed)
        frames.append(environment.render())
        while environment.agents:
            environment.step({a: int(draws.integers(4)) for a in environment.agents})
            frames.append(image := environment.render())
            state = environment.state()
            assert [[centre(image, x, y) for x in range(9)] for y in range(6)] == \
                [[expected[code] for code in row] for row in state]
    assert {(f.shape, f.dtype) for f in frames} == {((6 * 16, 9 * 16, 3), np.dtype(np.uint8))}
    assert len({f.tobytes() for f in frames}) > 40  # things moved


def test_a_map_is_text_a_file_or_a_world_map(tmp_path):
    (tmp_path / "start.map").write_text(NEAR_FUSION)
    for start in (NEAR_FUSION, tmp_path / "start.map", parse_map(NEAR_FUSION)):
        environment = parallel_env(map=start, render_mode="ansi", width=7, agents=4)
        environment.reset(seed=3)
        assert environment.render() == render_map(parse_map(NEAR_FUSION))
    (tmp_path / "bad.map").write_text("...\n.x.\n...\n")
    with pytest.raises(MapError, match="bad.map:2:2: unknown character 'x'"):
        parallel_env(map=tmp_path / "bad.map")


def test_bad_options_and_actions_are_refused():
    with pytest.raises(ValueError, match="do not fit"):
        parallel_env(width=3, height=3, agents=2, cubes=2)
    with pytest.raises(ValueError, match="agents=3, but the map has agents 4"):
        parallel_env(map=NEAR_FUSION, agents=3)
    with pytest.raises(ValueError, match="observation"):
        parallel_env(observation="pixels")
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env(render_mode="rgb_array_list")
    with pytest.raises(ValueError, match="cell_pixels must be at least 8"):
        parallel_env(cell_pixels=4)
    with pytest.raises(ValueError, match="max_ticks must be at least 1, got 0"):
        parallel_env(max_ticks=0)
    assert parallel_env(max_ticks=1).max_ticks == 1
    with pytest.raises(ValueError, match="seed"):
        parallel_env().reset(seed=-1)
    environment = parallel_env()
    environment.reset(seed=0)
    with pytest.raises(ValueError, match="missing"):
        environment.step({"yellow_0": 0})
    with pytest.raises(ValueError, match="blue_1: action 4"):
        environment.step({"yellow_0": 0, "blue_1": 4})
    assert environment.tick == 0  # nothing moved


# ------------------------------------------------- equality with igrl's own run of one world

LEARNER = LearnerSpec("olpomdp", {"alpha": 1.0, "beta": 0.8})
# Small and crowded, so that learners still close to random fuse a few times in one try.
CROWDED = """
.....
YybB.
.Bby.
...Y.
"""


def igrl_run(seed, episode, options, ticks, spec):
    """The in-process runtime on world `episode` of run `seed`: maps and fusions after every
    tick of one try, and the final tables."""
    environment = parallel_env(**options)  # only for its size and roster
    runtime = InProcessRuntime(world_seeds(seed, 1, first=episode), environment.rules)
    runtime.configure(environment.width, environment.height, environment.cube_colours)
    for colour in environment.agent_colours:
        runtime.add_agent(colour, spec)
    runtime.begin_try(environment.start)
    frames = [(render_map(runtime.world.snapshot(0)), int(runtime.tick_once()[0])) for _ in range(ticks)]
    return frames, [runtime.params(a) for a in range(len(environment.agent_colours))]


def pettingzoo_run(seed, episode, options, ticks, spec, observation):
    """The same through the PettingZoo API: igrl learners driven by the environment's
    observations, rewards and (for reduced observations) info["turns"]."""
    environment = parallel_env(**options, observation=observation, max_ticks=ticks, render_mode="ansi")
    observations, infos = environment.reset(seed=seed)
    for _ in range(episode):
        observations, infos = environment.reset()
    names = environment.possible_agents
    learners = [make_learner(spec, 1, world_seed(seed, episode), i) for i in range(len(names))]
    steps = [AgentStep(learner) for learner in learners]
    rewards = dict.fromkeys(names, 0.0)
    frames = []
    while environment.agents:
        tick, before = environment.tick, environment.render()
        actions = {}
        for i, name in enumerate(names):
            if observation == "raw":  # the agent-side step reduces, as in igrl's runtimes
                actions[name] = int(steps[i](np.array([observations[name]]), np.array([rewards[name]]),
                                             tick == 0, tick)[0])
            else:  # the learner acts in the turned frame; info["turns"] turns its action back
                if tick > 0:
                    learners[i].observe(np.array([rewards[name]]))
                else:
                    learners[i].begin_try(tick)
                turned = int(learners[i].act(np.array([observations[name]]), tick)[0])
                actions[name] = (turned + infos[name]["turns"]) % 4
        observations, rewards, _, _, infos = environment.step(actions)
        fused = sum(r > 0 for r in rewards.values())
        assert fused % 2 == 0
        frames.append((before, fused // 2))
    for i, name in enumerate(names):
        if observation == "raw":
            steps[i].finish(np.array([rewards[name]]))
        else:
            learners[i].observe(np.array([rewards[name]]))
    return frames, [learner.get_params() for learner in learners]


@pytest.mark.parametrize("observation", ["raw", "reduced"])
@pytest.mark.parametrize("setting", [
    ({"map": CROWDED}, 600, 0),
    ({"width": 5, "height": 4, "agents": 4, "cubes": 4}, 800, 2),
], ids=["map", "random-placement-episode-2"])
def test_an_olpomdp_learner_through_pettingzoo_is_igrls_own_run(setting, observation):
    options, ticks, episode = setting
    seed = 31
    expected_frames, expected_tables = igrl_run(seed, episode, options, ticks, LEARNER)
    frames, tables = pettingzoo_run(seed, episode, options, ticks, LEARNER, observation)
    assert len(frames) == ticks
    for t, (frame, expected) in enumerate(zip(frames, expected_frames)):
        assert frame == expected, f"tick {t}"
    assert sum(f for _, f in frames) > 0  # fusions happened, so rewards reached the learners
    for table, expected in zip(tables, expected_tables):
        assert np.array_equal(table, expected)
    assert any(np.abs(table).sum() > 0 for table in tables)  # some learned: the tables were really compared


def test_the_rules_options_reach_the_engine():
    environment = parallel_env(fusion_needs_both_agent_colours=False, fusion_reward=1.5, respawn_delay=2)
    assert environment.rules == Rules(False, 1.5, 2)

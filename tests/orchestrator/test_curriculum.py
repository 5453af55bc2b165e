"""Curriculum files: the shipped paper curriculum, and errors that say where."""

import tomllib

import pytest

from orchestrator.curriculum import CurriculumError, load_curriculum, parse_curriculum, to_toml


def test_the_paper_curriculum_is_table_1():
    c = load_curriculum("paper")
    assert [(e.ticks, e.tries) for e in c.experiments] == [
        (6, 750), (6, 500), (10, 750), (20, 750), (20, 750), (100, 75), (100, 75)]
    assert c.total_ticks == 60_000
    assert c.agent_colours == (0, 1) and c.cube_colours == (0, 1)
    first = c.experiments[0].start
    assert (first.width, first.height) == (6, 3)
    last = c.experiments[-1]
    assert last.start is None and (last.width, last.height) == (8, 8)


def write(tmp_path, text):
    path = tmp_path / "c.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("text, message", [
    ("version = 1\n", "no \\[\\[experiment\\]\\] tables"),
    ("version = 2\n[[experiment]]\nticks=1\ntries=1\nrandom={width=5,height=5}\n", "version 2"),
    ("[[experiment]]\nticks=0\ntries=1\nrandom={width=5,height=5}\n", "experiment 1: 'ticks' must be a positive"),
    ("[[experiment]]\nticks=3\ntries=1\n", "experiment 1: give exactly one of 'map', 'random' and 'auto'"),
    ("[[experiment]]\nticks=3\ntries=1\nmap='''\n....\n.Yx.\n....\n'''\n",
     "experiment 1 map:2:3: unknown character 'x'"),
    ("[[experiment]]\nticks=3\ntries=1\nmap='''\n...\n.Y.\n...\n'''\n[[experiment]]\nticks=3\ntries=1\nmap='''\n...\n.B.\n...\n'''\n",
     "experiment 2: its map's agents differ by colour"),
    ("[[experiment]]\nticks=3\ntries=1\nmap='''\n...\n.Y.\n...\n'''\n[[experiment]]\nticks=3\ntries=1\n"
     "random={width=5,height=5}\nagents=2\n", "experiment 2: 1 blue agents where the experiment before it has none"),
    ("[[experiment]]\nticks=3\ntries=1\nmap='''\n...\n.Y.\n...\n'''\nagents=4\n",
     "experiment 1: 'agents' and 'cubes' go with 'random'; a map brings its own"),
    ("[[experiment]]\nticks=3\ntries=1\nrandom={width=5,height=5}\nspeed=3\n", "unknown key\\(s\\) speed"),
    ("[[experiment]]\nticks=3\ntries=1\nrandom={width=5,height=5}\nagents=0\ncubes=2\n",
     "experiment 1: 'agents' must be an integer >= 1, got 0"),
    ("[[experiment]\nticks=3", "not valid TOML"),
])
def test_errors_name_the_place(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(CurriculumError, match=message) as error:
        load_curriculum(path)
    assert str(path) in str(error.value)


def test_errors_name_the_line_of_the_experiment_header(tmp_path):
    path = write(tmp_path, "# a comment\n\n[[experiment]]\nticks=3\ntries=1\nrandom={width=5,height=5}\n"
                           "agents=2\ncubes=2\n[[experiment]]\nticks=0\ntries=1\nrandom={width=5,height=5}\n")
    with pytest.raises(CurriculumError, match=f"^{path}:9: experiment 2: 'ticks' must be a positive"):
        load_curriculum(path)


def test_random_only_curricula_need_a_roster(tmp_path):
    path = write(tmp_path, "[[experiment]]\nticks=3\ntries=2\nrandom={width=5,height=5}\n")
    with pytest.raises(CurriculumError, match="number of agents and cubes"):
        load_curriculum(path)
    c = load_curriculum(path, agents=4, cubes=2)
    assert c.agent_colours == (0, 1, 0, 1) and c.total_ticks == 6
    with pytest.raises(CurriculumError, match="do not fit"):
        load_curriculum(path, agents=20, cubes=9)


def test_then_goes_on_with_random_placement_on_the_last_grid_and_roster(tmp_path):
    path = write(tmp_path, "[[experiment]]\nticks=3\ntries=2\nrandom={width=6,height=9}\nagents=3\ncubes=2\n")
    more = load_curriculum(path).then(50, 4).experiments[-1]
    assert (more.width, more.height, more.ticks, more.tries, more.start) == (6, 9, 50, 4, None)
    assert more.agent_colours == (0, 1, 0) and more.cube_colours == (0, 1)


@pytest.mark.parametrize("name", ["paper", "paper-grow"])
def test_a_shipped_curriculum_written_back_reads_as_itself(name):
    """to_toml (how a run records its curriculum) keeps every experiment, the group's growth too."""
    curriculum = load_curriculum(name)
    assert parse_curriculum(tomllib.loads(to_toml(curriculum)), "again").experiments == curriculum.experiments


def test_continues_finds_a_file_next_to_the_curriculum_from_any_working_directory(tmp_path, monkeypatch):
    folder = tmp_path / "curricula"
    folder.mkdir()
    (folder / "base.toml").write_text("[[experiment]]\nticks=4\ntries=2\nrandom={width=5,height=5}\n"
                                      "agents=2\ncubes=2\n")
    (folder / "more.toml").write_text('continues = "base.toml"\n[[experiment]]\nticks=7\ntries=3\n'
                                      "random={width=6,height=6}\n")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "base.toml").write_text("[[experiment]]\nticks=99\ntries=1\nrandom={width=9,height=9}\n"
                                         "agents=4\ncubes=4\n")  # a file of the same name where igrl runs
    monkeypatch.chdir(elsewhere)
    played = load_curriculum(folder / "more.toml").experiments
    assert [(e.ticks, e.tries, e.width) for e in played] == [(4, 2, 5), (7, 3, 6)]

"""Parameter files: round trip, atomic save, clear errors, copying to a larger roster."""

import argparse
import os
import re
import subprocess

import numpy as np
import pytest

from agent_worker import command
from agent_worker.params import (
    OutputPathError,
    ParamsFileError,
    PolicyTables,
    check_output,
    load,
    save,
    write_atomically,
)


def tables(replicas=2, agents=2):
    rng = np.random.default_rng(0)
    return PolicyTables(rng.normal(size=(replicas, agents, 256, 4)), [0, 1] * (agents // 2), {"alpha": 0.3})


def test_round_trip(tmp_path):
    path = tmp_path / "p.npz"
    save(path, tables())
    loaded = load(path)
    assert np.array_equal(loaded.theta, tables().theta)
    assert loaded.colours.tolist() == [0, 1] and loaded.meta == {"alpha": 0.3}
    assert [p.name for p in tmp_path.iterdir()] == ["p.npz"]  # no temporary file left behind


def test_a_failed_save_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "p.npz"
    save(path, tables())
    import agent_worker.params as params

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(params.np, "savez", broken)
    with pytest.raises(OSError):
        save(path, tables(replicas=5))
    assert load(path).theta.shape == (2, 2, 256, 4)
    assert [p.name for p in tmp_path.iterdir()] == ["p.npz"]


@pytest.mark.parametrize(
    "content, message",
    [
        (b"not a zip at all", "not an igrl parameter file"),
        (b"\x93NUMPY random bytes after a .npy magic", "not an igrl parameter file"),
        (None, "no such file"),
    ],
)
def test_unreadable_files(tmp_path, content, message):
    path = tmp_path / "p.npz"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ParamsFileError, match=message) as error:
        load(path)
    assert str(path) in str(error.value)


def test_wrong_contents_are_named(tmp_path):
    path = tmp_path / "p.npz"
    np.savez(path, theta=np.zeros((1, 2, 256, 4)))
    with pytest.raises(ParamsFileError, match="missing colours, format, meta, version"):
        load(path)
    np.savez(path, format="igrl-params", version=99, theta=np.zeros((1, 2, 256, 4)), colours=[0, 1], meta="{}")
    with pytest.raises(ParamsFileError, match="version 99"):
        load(path)
    np.savez(path, format="igrl-params", version=1, theta=np.zeros((1, 2, 100, 4)), colours=[0, 1], meta="{}")
    with pytest.raises(ParamsFileError, match=r"shape \(replicas, agents, 256 or 1024, 4\)"):
        load(path)
    np.savez(path, format="igrl-params", version=1, theta=np.full((1, 2, 256, 4), np.nan), colours=[0, 1], meta="{}")
    with pytest.raises(ParamsFileError, match="non-finite"):
        load(path)
    np.savez(path, format="igrl-params", version=1, theta=np.zeros((1, 2, 256, 4)), colours=[0, 1, 0], meta="{}")
    with pytest.raises(ParamsFileError, match="2 agents but 3 colours"):  # a colour per agent, no more, no less
        load(path)


def test_copies_to_a_larger_roster_go_by_colour_and_replica():
    t = tables(replicas=2, agents=2)
    theta = t.for_roster([0, 1, 0, 1, 0, 1], replicas=3)
    assert theta.shape == (3, 6, 256, 4)
    for world, replica in ((0, 0), (1, 1), (2, 0)):
        for agent in range(6):
            assert np.array_equal(theta[world, agent], t.theta[replica, agent % 2])
    with pytest.raises(ValueError, match="no learned blue agent to copy"):
        PolicyTables(np.zeros((1, 1, 256, 4)), [0]).for_roster([0, 1], 1)
    with pytest.raises(ValueError, match="colours are 0 .yellow. or 1 .blue., got \\[0, 5\\]"):
        PolicyTables(np.zeros((1, 2, 256, 4)), [0, 5])


def test_a_worker_starts_from_the_files_first_agent_of_its_colour_in_every_replica(tmp_path):
    from agent_worker.worker import starting_params

    theta = np.random.default_rng(1).normal(size=(2, 3, 256, 4))
    save(tmp_path / "p.npz", PolicyTables(theta, [0, 1, 1], {}))
    for colour, agent in ((0, 0), (1, 1)):
        chosen, lineage = starting_params(str(tmp_path / "p.npz"), colour)
        assert np.array_equal(chosen, theta[:, agent])
        assert lineage == {"parent_file": str(tmp_path / "p.npz"), "parent_agent": agent, "parent_replica": "all"}
    chosen, lineage = starting_params(str(tmp_path / "p.npz"), 1, agent=2, replica=1)
    assert np.array_equal(chosen, theta[1:2, 2]) and (lineage["parent_agent"], lineage["parent_replica"]) == (2, 1)


def test_a_worker_starts_from_the_agent_and_replica_it_is_given(tmp_path):
    """`--params-agent` picks the file's agent, `--params-replica` the replica every world takes."""
    theta = np.arange(3 * 3 * 256 * 4, dtype=np.float64).reshape(3, 3, 256, 4)
    save(tmp_path / "p.npz", PolicyTables(theta, [1, 1, 1]))
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    config = command.config_from(parser.parse_args(["--colour", "blue", "--params", str(tmp_path / "p.npz"),
                                                    "--params-agent", "2", "--params-replica", "1"]))
    assert np.array_equal(config.params, theta[1:2, 2])
    assert (config.lineage["parent_agent"], config.lineage["parent_replica"]) == (2, 1)
    every = command.config_from(parser.parse_args(["--colour", "blue", "--params", str(tmp_path / "p.npz"),
                                                   "--params-agent", "1"]))
    assert np.array_equal(every.params, theta[:, 1]) and every.lineage["parent_replica"] == "all"
    last = command.config_from(parser.parse_args(["--colour", "blue", "--params", str(tmp_path / "p.npz"),
                                                  "--params-replica", "2"]))
    assert np.array_equal(last.params, theta[2:3, 0])
    for option, message in (("--params-replica", "no replica 3 (it has 3)"),
                            ("--params-agent", "no agent 3 (it has 3)")):
        with pytest.raises(ParamsFileError, match=re.escape(f"{tmp_path / 'p.npz'}: {message}")):
            command.config_from(parser.parse_args(["--colour", "blue", "--params", str(tmp_path / "p.npz"),
                                                   option, "3"]))


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_outputs_follow_the_umask(tmp_path, umask):
    """Written atomically through mkstemp (which makes 0600), an output is as readable as any
    other file the user writes."""
    previous = os.umask(umask)
    try:
        write_atomically(tmp_path / "a.json", "{}\n")
        save(tmp_path / "p.npz", PolicyTables(np.zeros((1, 1, 256, 4)), [0]))
    finally:
        os.umask(previous)
    for name in ("a.json", "p.npz"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o666 & ~umask


def test_an_output_file_that_exists_and_is_not_writable_is_refused_before_any_work(tmp_path):
    """check_output (every --out, --checkpoint): a file there already that this user may not
    write is refused by name, not overwritten by the atomic rename at the end.  As root, whom
    file modes do not stop, the file is made immutable (chattr +i) instead."""
    target = tmp_path / "p.npz"
    save(target, tables())
    as_root = os.geteuid() == 0
    if as_root and subprocess.run(["chattr", "+i", str(target)], capture_output=True).returncode != 0:
        pytest.skip("root, on a file system without chattr +i: no file here is unwritable to this user")
    if not as_root:
        target.chmod(0o444)
    try:
        with pytest.raises(OutputPathError, match=re.escape(f"--out {target}: exists and is not writable")):
            check_output(str(target), "--out")
    finally:
        if as_root:
            subprocess.run(["chattr", "-i", str(target)], check=True)
        else:
            target.chmod(0o644)
    assert check_output(str(target), "--out") == target  # writable again: taken


def test_a_worker_connects_to_the_default_world_endpoint_unless_told_otherwise():
    """`igrl worker` connects to the world's default endpoint, tcp/127.0.0.1:7447 (docs/protocol.md,
    section 1), and listens on a free loopback port; --connect replaces the default."""
    config = command.rejoin_config(["--colour", "yellow"])
    assert config.connect == ("tcp/127.0.0.1:7447",) and config.listen == ("tcp/127.0.0.1:0",)
    assert command.rejoin_config(["--colour", "blue", "--connect", "tcp/127.0.0.1:9000"]).connect == \
        ("tcp/127.0.0.1:9000",)

"""A run's secret (protocol/secret.py): files only their owner reads, refused otherwise with one
line naming the file; a secret of the wrong shape refused; a session with the secret reaches a
session with it, and one without it, or with another, does not."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from protocol import secret as run_secret
from protocol.session import ANY_LOOPBACK_PORT, free_loopback_endpoint, open_session


def test_a_secret_file_is_written_for_its_owner_only_and_read_back(tmp_path):
    secret = run_secret.new_secret()
    path = run_secret.write_file(tmp_path / "run" / "secret", secret)
    assert path.stat().st_mode & 0o777 == 0o600 and run_secret.read_file(path) == secret


@pytest.mark.skipif(os.name != "posix", reason="file modes are POSIX")
def test_a_secret_file_others_may_read_is_refused(tmp_path):
    path = run_secret.write_file(tmp_path / "secret", run_secret.new_secret())
    path.chmod(0o644)
    with pytest.raises(run_secret.SecretError, match="others than its owner may read it; run chmod 600"):
        run_secret.read_file(path)


@pytest.mark.parametrize("text", ["short", "x" * 300, "has space in it but long enough", "colon:" * 5])
def test_a_secret_of_the_wrong_shape_is_refused(tmp_path, text):
    path = tmp_path / "secret"
    path.write_text(text)
    path.chmod(0o600)
    with pytest.raises(run_secret.SecretError, match="a secret is 16 to 256 characters"):
        run_secret.read_file(path)


@pytest.mark.parametrize("text", ["short", "has space in it but long enough"])
def test_an_igrl_secret_of_the_wrong_shape_is_refused_by_name(monkeypatch, text):
    monkeypatch.setenv(run_secret.VARIABLE, text)
    with pytest.raises(run_secret.SecretError, match="^IGRL_SECRET: a secret is 16 to 256 characters"):
        run_secret.from_environment()
    monkeypatch.setenv(run_secret.VARIABLE, " ")
    assert run_secret.from_environment() is None  # blank: unset


def test_igrl_attach_with_a_readable_secret_file_says_so_in_one_line(tmp_path):
    path = run_secret.write_file(tmp_path / "secret", run_secret.new_secret())
    path.chmod(0o640)
    igrl = Path(sys.executable).with_name("igrl")
    done = subprocess.run([str(igrl), "attach", "main", "--secret-file", str(path), "--colour", "blue"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stderr.strip().count("\n") == 0
    assert done.stderr.startswith(f"igrl attach: error: {path}: others than its owner may read it")


def test_only_a_session_with_the_secret_is_reached():
    secret = run_secret.new_secret()
    endpoint = free_loopback_endpoint()
    got: list[bytes] = []
    with open_session([endpoint], [], secret=secret) as listener:
        listener.declare_subscriber("t/**", lambda sample: got.append(sample.payload.to_bytes()))
        for name, key in (("with", secret), ("without", None), ("other", run_secret.new_secret())):
            with open_session([ANY_LOOPBACK_PORT], [endpoint], secret=key) as talker:
                time.sleep(0.5)
                talker.put("t/x", name.encode())
                time.sleep(0.3)
    assert got == [b"with"]


def test_the_file_zenoh_reads_the_secret_from_is_gone_once_the_session_is_open(tmp_path, monkeypatch):
    """zenoh's usrpwd authentication reads a dictionary file holding the secret: written for
    the owner only in the temporary folder, and removed as soon as zenoh has read it."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with open_session([ANY_LOOPBACK_PORT], [], secret=run_secret.new_secret()):
        assert list(tmp_path.glob("igrl-auth-*")) == []
    assert list(tmp_path.iterdir()) == []

"""Saves are atomic: a temporary file in the same directory, renamed when complete."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cartpole_rl import make_agent
from cartpole_rl.atomic import atomic_write


def test_complete_write_replaces_the_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "model.bin"
    target.write_bytes(b"old")
    with atomic_write(target) as tmp:
        assert tmp.parent == tmp_path and tmp != target
        tmp.write_bytes(b"new")
        assert target.read_bytes() == b"old"  # nothing visible until the block ends
    assert target.read_bytes() == b"new"
    assert os.listdir(tmp_path) == ["model.bin"]


@pytest.mark.parametrize("error", [OSError("disk full"), KeyboardInterrupt()])
def test_interrupted_write_keeps_the_old_file(tmp_path: Path, error: BaseException) -> None:
    target = tmp_path / "model.bin"
    target.write_bytes(b"old")
    with pytest.raises(type(error)), atomic_write(target) as tmp:
        tmp.write_bytes(b"half")
        raise error
    assert target.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["model.bin"]


def test_file_gets_the_permissions_of_a_plain_open(tmp_path: Path) -> None:
    (tmp_path / "plain").write_bytes(b"")
    with atomic_write(tmp_path / "atomic") as tmp:
        tmp.write_bytes(b"x")
    assert (tmp_path / "atomic").stat().st_mode == (tmp_path / "plain").stat().st_mode


def _half_npz(handle: Any, *args: Any, **kwargs: Any) -> None:
    handle.write(b"PK\x03\x04 half an npz")
    raise OSError("disk full")


def _half_file(obj: Any, path: Any, *args: Any, **kwargs: Any) -> None:
    Path(path).write_bytes(b"PK\x03\x04 half a file")
    raise OSError("disk full")


def _half_sb3(path: Any, *args: Any, **kwargs: Any) -> None:
    _half_file(None, path)


@pytest.mark.parametrize(
    ("name", "filename"),
    [("q-learning", "q.npz"), ("sb3-ppo", "ppo.zip"), ("torchrl-dqn", "q.pt")],
)
def test_failed_save_leaves_the_saved_agent_intact(
    name: str, filename: str, tmp_path: Path, monkeypatch
) -> None:
    agent = make_agent(name, seed=0)
    path = agent.save(tmp_path / filename)
    assert os.listdir(tmp_path) == [filename]
    old = path.read_bytes()

    if name == "q-learning":
        monkeypatch.setattr(np, "savez", _half_npz)
    elif name == "sb3-ppo":
        monkeypatch.setattr(agent.model, "save", _half_sb3)
    else:
        import torch

        monkeypatch.setattr(torch, "save", _half_file)
    with pytest.raises(OSError, match="disk full"):
        agent.save(path)

    assert path.read_bytes() == old
    assert os.listdir(tmp_path) == [filename]
    monkeypatch.undo()
    loaded = type(agent).load(path)
    obs = np.zeros((3, 4))
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], agent.predict(obs, deterministic=True)[0]
    )

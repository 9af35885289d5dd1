"""Loading a saved agent never runs code from the file (issue 14, section 1).

Every hostile file here carries a pickle whose ``__reduce__`` runs ``touch MARKER``; each test
first shows that the payload does fire when unpickled the ordinary way (so a missing marker
means something), then that cartpole-rl refuses the file, or loads it without reading the
pickle, and the marker is never created.
"""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import re
import shlex
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import stable_baselines3 as sb3
import torch
from packaging.version import Version
from stable_baselines3.common import save_util

from cartpole_rl import make_agent
from cartpole_rl.agents import get_spec
from cartpole_rl.agents.sb3_files import SB3Zip
from cartpole_rl.cli import main
from cartpole_rl.errors import UnsafeFileError, UsageError

OBS = np.random.default_rng(0).normal(scale=[1.0, 1.0, 0.1, 1.0], size=(200, 4)).astype(np.float32)


class Touch:
    """Unpickling this runs ``touch <marker>``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Any, tuple[str]]:
        return os.system, (f"touch {shlex.quote(str(self.marker))}",)


def hostile_entry(marker: Path) -> dict[str, str]:
    """A ``data`` entry as SB3 writes a pickled attribute, holding the payload."""
    payload = base64.b64encode(pickle.dumps(Touch(marker))).decode()
    return {":type:": "x", ":serialized:": payload}


def rewrite_zip(source: Path, target: Path, **members: bytes) -> Path:
    """A copy of the zip ``source`` with ``members`` (name -> bytes) replaced or added."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            if name not in members:
                new.writestr(name, old.read(name))
        for name, content in members.items():
            new.writestr(name, content)
    return target


def zip_data(path: Path) -> dict[str, Any]:
    with zipfile.ZipFile(path) as archive:
        return json.loads(archive.read("data"))


def with_data(source: Path, target: Path, data: dict[str, Any]) -> Path:
    return rewrite_zip(source, target, data=json.dumps(data).encode())


def load(name: str, path: Path) -> Any:
    return get_spec(name).load(path)


@pytest.fixture
def good_zip(tmp_path: Path) -> Path:
    return make_agent("sb3-ppo", seed=0).save(tmp_path / "good.zip")


# -- SB3 zips: pickled entries in `data` ----------------------------------------------------
def test_cli_refuses_unknown_pickled_entry(good_zip: Path, tmp_path: Path, capsys) -> None:
    marker = tmp_path / "MARKER"
    evil = with_data(
        good_zip, tmp_path / "evil.zip", {**zip_data(good_zip), "foo": hostile_entry(marker)}
    )

    status = main(["evaluate", "sb3-ppo", "--load", str(evil)])

    err = capsys.readouterr().err
    assert not marker.exists()
    assert status == 1
    assert err.strip() == (
        f"cartpole-rl: failed: {str(evil)!r} holds pickled Python objects in 'foo' that "
        "cartpole-rl does not know; refusing to load (it could run code)."
    )
    # the same file through SB3 alone runs the payload: the refusal above is what stops it
    save_util.load_from_zip_file(evil, device="cpu")
    assert marker.exists()


def test_pickles_of_known_entries_are_never_read(tmp_path: Path) -> None:
    """Every serialized entry's pickle swapped for the payload, readable fields kept: the
    agent loads from those fields alone and predicts exactly as the saved one."""
    marker = tmp_path / "MARKER"
    saved = make_agent("sb3-ppo", seed=0)
    good_zip = saved.save(tmp_path / "good.zip")
    data = zip_data(good_zip)
    payload = hostile_entry(marker)[":serialized:"]
    swapped = [
        key for key, value in data.items() if isinstance(value, dict) and ":serialized:" in value
    ]
    for key in swapped:
        data[key][":serialized:"] = payload
    evil = with_data(good_zip, tmp_path / "evil.zip", data)
    assert {"policy_class", "observation_space", "action_space", "policy_kwargs"} <= set(swapped)

    agent = load("sb3-ppo", evil)

    assert not marker.exists()
    np.testing.assert_array_equal(
        agent.predict(OBS, deterministic=True)[0], saved.predict(OBS, deterministic=True)[0]
    )


@pytest.fixture
def no_unpickling(monkeypatch) -> None:
    """SB3's unpickler of ``data`` entries raises (``json_to_data`` lets AssertionError out)."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("SB3 unpickled an entry of the data JSON")

    monkeypatch.setattr(save_util.cloudpickle, "loads", refuse)


@pytest.mark.parametrize("name", ["sb3-a2c", "sb3-dqn", "sb3-ppo"])
def test_own_zips_load_without_sb3_unpickling(name: str, tmp_path: Path, request) -> None:
    agent = make_agent(name, seed=0)
    path = agent.save(tmp_path / "own.zip")
    expected = agent.predict(OBS, deterministic=True)[0]
    request.getfixturevalue("no_unpickling")
    with pytest.raises(AssertionError, match="SB3 unpickled"):  # the guard works
        save_util.load_from_zip_file(path, device="cpu")

    loaded = load(name, path)

    np.testing.assert_array_equal(loaded.predict(OBS, deterministic=True)[0], expected)
    assert loaded.params == agent.params


@pytest.mark.parametrize(
    ("key", "entry", "named"),
    [
        (
            "policy_kwargs",
            {":type:": "<class 'dict'>", "activation_fn": "<class 'evil.Act'>"},
            "evil.Act",
        ),
        ("observation_space", {":type:": "<class 'gymnasium.spaces.dict.Dict'>"}, "Dict"),
        (
            "policy_class",
            {
                ":type:": "<class 'abc.ABCMeta'>",
                "__module__": "evil",
                "__init__": "<function ActorCriticPolicy.__init__ at 0x1>",
            },
            "evil.ActorCriticPolicy",
        ),
        ("clip_range_vf", {":type:": "<class 'function'>"}, "function"),
    ],
)
def test_known_entries_that_do_not_rebuild_are_refused(
    good_zip: Path, tmp_path: Path, key: str, entry: dict[str, str], named: str
) -> None:
    marker = tmp_path / "MARKER"
    data = zip_data(good_zip)
    data[key] = {**entry, ":serialized:": hostile_entry(marker)[":serialized:"]}
    evil = with_data(good_zip, tmp_path / "evil.zip", data)

    with pytest.raises(UnsafeFileError, match=f"in '{key}'.*{named}.*refusing to load"):
        load("sb3-ppo", evil)
    assert not marker.exists()


def test_saved_env_id_is_dropped(good_zip: Path, tmp_path: Path) -> None:
    """A plain ``env`` entry would be ``gym.make``'d by SB3's load (importing its module)."""
    data = {**zip_data(good_zip), "env": "no_such_module_xyz:Evil-v0"}
    agent = load("sb3-ppo", with_data(good_zip, tmp_path / "env.zip", data))
    assert agent.model.env is None


# -- SB3 zips: the weights ---------------------------------------------------------------------
@pytest.mark.parametrize("member", ["policy.pth", "policy.optimizer.pth", "pytorch_variables.pth"])
def test_hostile_weights_in_sb3_zip_are_refused(
    good_zip: Path, tmp_path: Path, capsys, member: str
) -> None:
    marker = tmp_path / "MARKER"
    weights = io.BytesIO()
    torch.save({"x": Touch(marker)}, weights)
    evil = rewrite_zip(good_zip, tmp_path / "evil.zip", **{member: weights.getvalue()})

    status = main(["evaluate", "sb3-ppo", "--load", str(evil)])

    err = capsys.readouterr().err
    assert status == 1 and not marker.exists()
    assert re.search(rf"in {member!r} \(refused global \w+\.system\) .* refusing to load", err)
    if Version(sb3.__version__) >= Version("2.8"):
        # SB3 >= 2.8 reads weights with torch.load(weights_only=True): refused there too
        with pytest.raises(pickle.UnpicklingError):
            save_util.load_from_zip_file(evil, device="cpu", load_data=False)
        assert not marker.exists()
    # (SB3 2.7 reads them with weights_only=False: our check, before SB3 sees the file, is
    # what keeps it from running)
    torch.load(io.BytesIO(weights.getvalue()), weights_only=False)  # the payload is real
    assert marker.exists()


# -- torchrl and npz files ---------------------------------------------------------------------
def test_hostile_torchrl_file_is_refused(tmp_path: Path, capsys) -> None:
    import torchrl  # noqa: F401

    from cartpole_rl.agents.torchrl import SAVE_FORMAT

    marker = tmp_path / "MARKER"
    evil = tmp_path / "evil.pt"
    content = {"format": SAVE_FORMAT, "agent": "torchrl-dqn", "params": {}}
    torch.save({**content, "observation_shape": [4], "state_dicts": Touch(marker)}, evil)

    status = main(["evaluate", "torchrl-dqn", "--load", str(evil)])

    err = capsys.readouterr().err
    assert status == 1 and not marker.exists()
    assert f"{str(evil)!r} holds pickled Python objects (refused global " in err
    torch.load(evil, weights_only=False)
    assert marker.exists()


def test_hostile_npz_is_refused(tmp_path: Path, capsys) -> None:
    marker = tmp_path / "MARKER"
    good = make_agent("q-learning", seed=0).save(tmp_path / "q.npz")
    with np.load(good) as saved:
        arrays = dict(saved)
    evil = tmp_path / "evil.npz"
    np.savez(evil, **{**arrays, "array/q": np.array([Touch(marker)], dtype=object)})

    status = main(["evaluate", "q-learning", "--load", str(evil)])

    err = capsys.readouterr().err
    assert status == 1 and not marker.exists()
    assert "holds pickled Python objects in 'array/q' (an object array)" in err
    with np.load(evil, allow_pickle=True) as unsafe:  # what allow_pickle=True would do
        unsafe["array/q"]
    assert marker.exists()


# -- zips of plain SB3 and rl_zoo3 -------------------------------------------------------------
def zoo_linear_schedule(initial_value: float) -> Any:
    """rl_zoo3.utils.linear_schedule (a closure: pickled by value, no readable fields)."""

    def func(progress_remaining: float) -> float:
        return progress_remaining * initial_value

    return func


PLAIN = {
    "sb3-ppo": ("PPO", {"n_steps": 64, "batch_size": 64, "n_epochs": 2}),
    "sb3-a2c": ("A2C", {"n_steps": 20}),
    "sb3-dqn": ("DQN", {"learning_starts": 50, "train_freq": (8, "episode"), "buffer_size": 500}),
}


@pytest.mark.parametrize("name", sorted(PLAIN))
def test_plain_sb3_zips_load_and_predict_the_same(name: str, tmp_path: Path, request) -> None:
    algo_name, kwargs = PLAIN[name]
    model = getattr(sb3, algo_name)("MlpPolicy", "CartPole-v1", seed=0, device="cpu", **kwargs)
    model.learn(200)
    path = tmp_path / "plain.zip"
    model.save(path)
    assert "_cartpole_rl" not in zip_data(path)
    request.getfixturevalue("no_unpickling")

    agent = load(name, path)

    np.testing.assert_array_equal(
        agent.predict(OBS, deterministic=True)[0], model.predict(OBS, deterministic=True)[0]
    )
    loaded = agent.model
    assert type(loaded.policy.optimizer) is type(model.policy.optimizer)  # A2C: RMSprop
    assert loaded.observation_space == model.observation_space
    assert loaded.action_space == model.action_space
    if name == "sb3-dqn":  # read from the pickle's opcodes, not unpickled
        assert loaded.train_freq == model.train_freq
    if name == "sb3-ppo":
        assert repr(loaded.clip_range) == repr(model.clip_range)


def test_rl_zoo3_style_zip_loads(tmp_path: Path, request) -> None:
    """rl_zoo3 saves schedules as functions; they are rebuilt from the agent's params
    (``sb3-ppo``'s defaults are the zoo's CartPole-v1 ``lin_1e-3`` / ``lin_0.2``)."""
    model = sb3.PPO(
        "MlpPolicy",
        "CartPole-v1",
        n_steps=32,
        batch_size=32,
        learning_rate=zoo_linear_schedule(1e-3),
        clip_range=zoo_linear_schedule(0.2),
        seed=0,
        device="cpu",
    )
    model.learn(64)
    model.save(tmp_path / "zoo.zip")
    serialized = SB3Zip(tmp_path / "zoo.zip", "").serialized()
    assert serialized["learning_rate"].keys() == {":type:", ":serialized:"}
    request.getfixturevalue("no_unpickling")

    agent = load("sb3-ppo", tmp_path / "zoo.zip")

    np.testing.assert_array_equal(
        agent.predict(OBS, deterministic=True)[0], model.predict(OBS, deterministic=True)[0]
    )
    for key in ("learning_rate", "clip_range"):
        rebuilt = getattr(agent.model, key)
        assert [rebuilt(p) for p in (1.0, 0.5)] == pytest.approx(
            [getattr(model, key)(p) for p in (1.0, 0.5)]
        )


def test_not_a_zip_and_no_data_are_usage_errors(tmp_path: Path) -> None:
    text = tmp_path / "notes.zip"
    text.write_text("not a model")
    empty = tmp_path / "empty.zip"
    with zipfile.ZipFile(empty, "w") as archive:
        archive.writestr("other", "x")
    with pytest.raises(UsageError, match="is not a saved sb3-ppo model: BadZipFile"):
        load("sb3-ppo", text)
    with pytest.raises(UsageError, match="it has no 'data' entry"):
        load("sb3-ppo", empty)

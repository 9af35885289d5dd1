"""Recording files: any file RecordEpisodes writes replays; any damage to one is an error naming
the line.

Files are recorded by RecordEpisodes on CartPole-v1 with seeded random actions (seeded and
seedless resets, episodes that end and episodes cut short), then reordered, truncated, garbled
byte by byte or field by field. ``replay`` of an intact file (in any line order, with blank
lines) reproduces it; a damaged one either still reproduces (a change that means the same, like
``1`` for ``1.0``) or raises RecordingError / ReplayMismatchError naming ``path:line`` in one
line; ``cartpole-rl replay`` then exits 2 or 1 with that line. Never another exception.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from cartpole_rl.cli import main
from cartpole_rl.errors import CartpoleRLError
from cartpole_rl.wrappers import (
    RecordEpisodes,
    RecordingError,
    ReplayMismatchError,
    load_episodes,
    replay,
)

# Each example records and replays a few short episodes (milliseconds each).
FILES = settings(suppress_health_check=[HealthCheck.function_scoped_fixture])

#: One episode of a plan: (reset seed or None for a seedless reset, seed of the random
#: actions, at most this many steps before the next reset cuts it short).
episode_plans = st.tuples(
    st.one_of(st.none(), st.integers(0, 2**31 - 1)), st.integers(0, 2**16), st.integers(1, 40)
)
plans = st.lists(episode_plans, min_size=1, max_size=4)


def record(path: Path, plan: list[tuple[int | None, int, int]]) -> list[dict[str, Any]]:
    """Play ``plan`` on CartPole-v1 under RecordEpisodes; return the episodes it kept."""
    env = RecordEpisodes(gym.make("CartPole-v1"), path, keep=True)
    env.reset(seed=12345)  # a seedless first episode continues from a seeded generator
    for seed, action_seed, max_steps in plan:
        env.reset(seed=seed)
        rng = np.random.default_rng(action_seed)
        for _ in range(max_steps):
            *_, terminated, truncated, _ = env.step(int(rng.integers(0, 2)))
            if terminated or truncated:
                break
    env.close()
    return [episode.to_dict() for episode in env.episodes]


def recorded_file(tmp: Path, plan: list[tuple[int | None, int, int]]) -> tuple[Path, list[bytes]]:
    path = tmp / "episodes.jsonl"
    record(path, plan)
    return path, path.read_bytes().splitlines(keepends=True)


def fresh_dir(tmp_path_factory: Any) -> Path:
    return Path(tmp_path_factory.mktemp("rec"))


def names_line(error: BaseException, path: Path, line: int) -> bool:
    return f"{path}:{line}" in str(error) and "\n" not in str(error)


def replay_or_error(path: Path) -> list[dict[str, Any]] | CartpoleRLError:
    """The replayed episodes, or the package's error; any other exception fails the test."""
    try:
        return [episode.to_dict() for episode in replay(path)]
    except (RecordingError, ReplayMismatchError) as error:
        return error


@FILES
@given(plans, st.data())
def test_any_recorded_file_replays_exactly(tmp_path_factory, plan, data):
    path = fresh_dir(tmp_path_factory) / "run.jsonl"
    kept = record(path, plan)
    assert [e.to_dict() for e in load_episodes(path)] == kept
    assert [e.to_dict() for e in replay(path)] == kept
    k = data.draw(st.integers(-len(kept), len(kept) - 1))
    assert [e.to_dict() for e in replay(path, episode=k)] == [kept[k]]
    seeds = [seed for seed, *_ in plan]
    assert [e["seed"] for e in kept][-len(plan) :] == seeds or any(e["steps"] == 0 for e in kept)
    for episode in kept:  # seedless resets replay from the generator state
        assert (episode["seed"] is None) == (episode["rng_state"] is not None)


@FILES
@given(plans, st.randoms(use_true_random=False), st.lists(st.integers(0, 8), max_size=3))
def test_lines_in_any_order_with_blank_lines_replay_in_that_order(
    tmp_path_factory, plan, random, blanks
):
    path, lines = recorded_file(fresh_dir(tmp_path_factory), plan)
    kept = [json.loads(line) for line in lines]
    order = list(range(len(lines)))
    random.shuffle(order)
    shuffled = [lines[i] for i in order]
    for at in blanks:
        shuffled.insert(min(at, len(shuffled)), b"  \n")
    path.write_bytes(b"".join(shuffled))
    assert [e.to_dict() for e in replay(path)] == [kept[i] for i in order]


@FILES
@given(plans, st.data())
def test_a_truncated_file_is_its_whole_lines_or_an_error_naming_the_cut_line(
    tmp_path_factory, plan, data
):
    path, lines = recorded_file(fresh_dir(tmp_path_factory), plan)
    whole = b"".join(lines)
    cut = data.draw(st.integers(0, len(whole) - 1))
    path.write_bytes(whole[:cut])
    complete = whole[:cut].count(b"\n")  # lines that survived with their newline
    partial = whole[:cut].split(b"\n")[-1]
    result = replay_or_error(path)
    if partial and partial != lines[complete].rstrip(b"\n"):  # cut inside line complete + 1
        assert isinstance(result, RecordingError), result
        assert names_line(result, path, complete + 1) and "not JSON" in str(result)
    elif complete == 0 and not partial:
        assert isinstance(result, RecordingError) and "holds no episode" in str(result)
    else:
        n = complete + (1 if partial else 0)
        assert result == [json.loads(line) for line in lines[:n]]


@FILES
@given(plans, st.data())
@example(plan=[(3, 7, 20)], data=None)  # the fixed edits below, on one seeded episode
def test_a_garbled_byte_is_an_error_naming_its_line_or_still_replays(
    tmp_path_factory, capsys, plan, data
):
    path, lines = recorded_file(fresh_dir(tmp_path_factory), plan)
    if data is None:
        edits = [(0, 5, b"\xff"), (0, 0, b"["), (0, len(lines[0]) - 2, b"]")]
    else:
        line = data.draw(st.integers(0, len(lines) - 1))
        at = data.draw(st.integers(0, len(lines[line]) - 1))
        byte = data.draw(st.one_of(st.binary(min_size=1, max_size=1), st.sampled_from(
            [b"", b"0", b"9", b"-", b".", b"e", b'"', b"{", b"[", b",", b" ", b"\xc3", b"\n"]
        )))  # fmt: skip
        edits = [(line, at, byte)]
    for line, at, byte in edits:
        damaged = list(lines)
        damaged[line] = lines[line][:at] + byte + lines[line][at + 1 :]
        path.write_bytes(b"".join(damaged))
        result = replay_or_error(path)
        if isinstance(result, CartpoleRLError):
            # a new newline makes two lines of one: the error is on one of them
            assert names_line(result, path, line + 1) or (
                byte == b"\n" and names_line(result, path, line + 2)
            ), result
            capsys.readouterr()
            code = main(["replay", str(path), "--json"])
            out, err = capsys.readouterr()
            assert code == (2 if isinstance(result, RecordingError) else 1)
            assert out == "" and err.count("\n") == 1 and f"{path}:" in err
        else:  # an edit that still reads (a space, a digit of a float, ...): the rest is intact
            original = [json.loads(text) for text in lines]
            if byte == b"\n":  # only a blank piece and the whole line both read
                assert result == original
            else:
                assert len(result) == len(original)
                assert [e for i, e in enumerate(result) if i != line] == [
                    e for i, e in enumerate(original) if i != line
                ]


def json_values() -> st.SearchStrategy[Any]:
    leaves = st.one_of(
        st.none(),
        st.booleans(),
        st.integers(-(10**20), 10**20),
        st.floats(allow_nan=False),
        st.text(max_size=5),
    )
    return st.recursive(
        leaves,
        lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner),
        max_leaves=6,
    )


FIELDS = [
    "format", "version", "env_id", "env_kwargs", "env_spec", "seed", "options", "rng_state",
    "actions", "rewards", "observations", "terminated", "truncated", "steps", "return",
]  # fmt: skip


@st.composite
def field_edits(draw: Any, record: dict[str, Any]) -> tuple[str, Any]:
    """``(field, new value)``: any JSON, or a value close to the recorded one."""
    name = draw(st.sampled_from(FIELDS))
    old = record[name]
    near: list[Any] = []
    if name in ("actions", "rewards", "observations") and old:
        i = draw(st.integers(0, len(old) - 1))
        changed = list(old)
        if name == "actions":
            changed[i] = draw(st.sampled_from([1 - old[i], 2, -1, float(old[i]), [old[i]]]))
        elif name == "rewards":
            changed[i] = draw(st.sampled_from([0.0, 2.0, old[i] + 1e-9, "1", True]))
        else:
            j = draw(st.integers(0, len(old[i]) - 1))
            row = list(old[i])
            row[j] = draw(st.sampled_from([row[j] + 1e-7, -row[j] if row[j] else 1.0, None]))
            changed[i] = draw(st.sampled_from([row, row[:-1], [row]]))
        near += [changed, old[::-1], old[:-1], old + old[-1:]]
    elif name == "seed":
        near += [None if old is not None else 0, (old or 0) + 1, -1, True, str(old), 1.5]
    elif name in ("terminated", "truncated"):
        near += [not old, int(old), None]
    elif name in ("steps", "return"):
        near += [old + 1, old - 1, str(old), None]
    elif name == "rng_state":
        near += [{}, {"bit_generator": "PCG64"}, {"bit_generator": "random", "state": {}}]
        if old is not None:
            near += [{**old, "state": {"state": 1, "inc": "x"}}, {**old, "bit_generator": "MT"}]
    elif name == "env_spec" and old is not None:
        spec = json.loads(old)
        for key, value in [
            ("id", "CartPole-v0"),
            ("entry_point", "os:system"),
            ("kwargs", {"command": "exit 3"}),
            ("max_episode_steps", 5),
            ("additional_wrappers", [{"name": "x", "entry_point": "os:getcwd", "kwargs": {}}]),
        ]:
            near.append(json.dumps({**spec, key: value}))
        near += [old[:-1], "{}", "[]"]
    elif name == "env_id":
        near += ["CartPole-v0", "NoSuchEnv-v0", "os:system"]
    elif name == "env_kwargs":
        near += [{"length": 0.9}, {"render_mode": "human"}]
    return name, draw(st.one_of(st.sampled_from(near), json_values()) if near else json_values())


#: Edits that may mean the same as the recording: CartPole ignores options it does not know,
#: an env_spec of null falls back to env_id and env_kwargs (the same plain CartPole-v1), a
#: shorter episode limit matters only to episodes that reach it, and env_id may be left out
#: (null) where env_spec names the env.
MAY_REPLAY = ("options", "env_spec")


@FILES
@given(plans, st.data())
def test_a_changed_field_is_an_error_naming_its_line(tmp_path_factory, plan, data):
    path, lines = recorded_file(fresh_dir(tmp_path_factory), plan)
    line = data.draw(st.integers(0, len(lines) - 1))
    recorded = json.loads(lines[line])
    name, value = data.draw(field_edits(recorded))
    changed = dict(recorded)
    if value is None and name in ("steps", "return") and data.draw(st.booleans()):
        del changed[name]  # optional summaries may be left out
    else:
        changed[name] = value
    damaged = list(lines)
    damaged[line] = (json.dumps(changed) + "\n").encode()
    path.write_bytes(b"".join(damaged))
    result = replay_or_error(path)
    same = (
        json.dumps(changed, sort_keys=True) == json.dumps(recorded, sort_keys=True)
        or (name in changed and equal_numbers(changed[name], recorded[name]))
        or (name == "env_id" and value is None and recorded["env_spec"] is not None)
    )
    if isinstance(result, CartpoleRLError):
        assert names_line(result, path, line + 1), result
    elif not same and name not in MAY_REPLAY and name in changed:
        pytest.fail(f"changing {name} to {value!r} still replayed")


def equal_numbers(a: Any, b: Any) -> bool:
    """Python's ``==`` on JSON data without booleans: ``1 == 1.0`` means the same number."""
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(equal_numbers(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, int | float) and isinstance(b, int | float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return bool(a == b) and type(a) is type(b)


CALLS: list[dict[str, Any]] = []


def spy(*args: Any, **kwargs: Any) -> Any:
    """Stands for any callable a crafted file could name (``os:system``): it must not run."""
    CALLS.append(kwargs)
    return gym.make("CartPole-v1").unwrapped if not args else args[0]


@pytest.mark.parametrize(
    "change",
    [
        {"entry_point": f"{__name__}:spy", "kwargs": {"command": "echo crafted"}},
        {"additional_wrappers": [{"name": "x", "entry_point": f"{__name__}:spy", "kwargs": {}}]},
        {"entry_point": "os:getcwd"},
        {"entry_point": "no_such_module:Env"},
    ],
)
def test_a_crafted_env_spec_cannot_make_replay_call_anything(tmp_path, change):
    path, lines = recorded_file(tmp_path, [(3, 1, 5)])
    data = json.loads(lines[0])
    spec = {**json.loads(data["env_spec"]), **change}
    data.update(env_spec=json.dumps(spec), env_kwargs=spec["kwargs"])
    path.write_text(json.dumps(data) + "\n")
    CALLS.clear()
    with pytest.raises(RecordingError, match=r"entry_point|wrapper") as error:
        replay(path)
    assert CALLS == [] and names_line(error.value, path, 1)

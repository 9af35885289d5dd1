"""Nothing we read imports what it names, and no output is written through a symbolic link.

The corpus (``hostile/corpus_ids.py``) runs each hostile recording, sweep file, plan, run file
and ``--env`` flag through the command line in a child; the tests below pin the rest: a
recording whose stack names a file-writing wrapper leaves the file alone, a recorder in a
recorded stack is not rebuilt, and ``--record`` / ``--video`` replace a link at their path.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import gymnasium as gym
import pytest
from hostile.corpus_ids import write_cases
from hostile.runner import assert_refused, check_outcome, run_cases, run_cli

import cartpole_rl
from cartpole_rl.cli import main
from cartpole_rl.env_ids import resolve_env_id
from cartpole_rl.errors import UnknownEnvironmentError, UsageError
from cartpole_rl.wrappers import (
    ObservationNoise,
    Perturb,
    RecordEpisodes,
    RecordingError,
    SolvedCheck,
    load_episodes,
    record_agent,
    render_video,
    replay,
    save_episodes,
)

ZEN = "Beautiful is better than ugly"  # what importing `this` prints


def _names() -> list[str]:
    with tempfile.TemporaryDirectory() as directory:
        return [case.name for case in write_cases(Path(directory))]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict, dict]:
    """The cases' directory, the cases and their outcomes (run a few at once) by name."""
    directory = tmp_path_factory.mktemp("corpus_ids")
    cases = {case.name: case for case in write_cases(directory)}
    return directory, cases, run_cases(cases.values(), directory)


@pytest.mark.parametrize("name", _names())
def test_a_hostile_id_is_refused_and_imports_nothing(
    corpus: tuple[Path, dict, dict], name: str
) -> None:
    directory, cases, outcomes = corpus
    outcome = check_outcome(cases[name], outcomes[name], directory)
    assert ZEN not in outcome.stdout + outcome.stderr


def test_resolve_env_id_reads_the_registry_only() -> None:
    assert resolve_env_id("cartpole_rl/CartPole-v1").id == "cartpole_rl/CartPole-v1"
    with pytest.raises(UsageError, match="names a module"):
        resolve_env_id("this:CartPole-v1")
    with pytest.raises(UnknownEnvironmentError, match="did you mean 'CartPole-v1'"):
        resolve_env_id("CartPole-v2")
    with pytest.raises(UsageError, match="expected a Gymnasium env id"):
        resolve_env_id(None)


def _episode_line(max_steps: int = 5) -> dict:
    episode = record_agent(
        cartpole_rl.make_agent("lqr"), "CartPole-v1", seed=0, max_steps=max_steps
    )
    return episode.to_dict()


def test_a_recorded_monitor_wrapper_leaves_its_file_alone(tmp_path: Path) -> None:
    victim = tmp_path / "victim.monitor.csv"
    victim.write_text("precious\n")
    line = _episode_line()
    spec = json.loads(line["env_spec"])
    spec["additional_wrappers"] = [
        {
            "name": "Monitor",
            "entry_point": "stable_baselines3.common.monitor:Monitor",
            "kwargs": {"filename": str(tmp_path / "victim"), "override_existing": True},
        }
    ]
    line["env_spec"] = json.dumps(spec)
    (tmp_path / "monitor.jsonl").write_text(json.dumps(line) + "\n")
    outcome = run_cli("replay", "monitor.jsonl", cwd=tmp_path)
    assert_refused(outcome, names="Monitor")
    assert victim.read_text() == "precious\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["monitor.jsonl", "victim.monitor.csv"]


def test_a_recorder_in_a_recorded_stack_is_not_rebuilt(tmp_path: Path) -> None:
    inner, outer = tmp_path / "inner.jsonl", tmp_path / "outer.jsonl"
    env = RecordEpisodes(RecordEpisodes(gym.make("CartPole-v1"), inner), outer)
    env.reset(seed=4)
    for _ in range(5):
        env.step(1)
    env.close()
    assert "RecordEpisodes" in load_episodes(outer)[0].env_spec
    inner.unlink()
    assert len(replay(outer)) == 1
    assert not inner.exists()  # the replay did not write the inner recorder's file


def test_a_recorded_wrapper_stack_replays_from_the_allow_list(tmp_path: Path) -> None:
    path = tmp_path / "stack.jsonl"
    base = gym.make("cartpole_rl/CartPole-v1", length=0.7)
    env = RecordEpisodes(SolvedCheck(ObservationNoise(Perturb(base, "realworld-easy"), 0.01)), path)
    for seed in (1, 2):
        env.reset(seed=seed)
        for _ in range(8):
            env.step(seed % 2)
    env.close()
    names = [w["name"] for w in json.loads(load_episodes(path)[0].env_spec)["additional_wrappers"]]
    assert names == ["Perturb", "ObservationNoise", "SolvedCheck"]
    assert [e.steps for e in replay(path)] == [8, 8]


def test_a_wrapper_kwarg_that_is_not_plain_data_is_refused(tmp_path: Path) -> None:
    line = _episode_line()
    spec = json.loads(line["env_spec"])
    kwargs = {
        "perturbation": {"name": "x", "ranges": {"length": [[0.4, 0.6]]}, "obs_noise": {"a/b": 1}}
    }
    spec["additional_wrappers"] = [
        {"name": "Perturb", "entry_point": "cartpole_rl.wrappers.perturb:Perturb", "kwargs": kwargs}
    ]
    line["env_spec"] = json.dumps(spec)
    path = tmp_path / "kwargs.jsonl"
    path.write_text(json.dumps(line) + "\n")
    with pytest.raises(RecordingError, match=r"kwargs.jsonl:1 .*not a plain name"):
        replay(path)


def _link(tmp_path: Path, name: str) -> tuple[Path, Path]:
    target = tmp_path / "target.txt"
    target.write_text("precious\n")
    link = tmp_path / name
    link.symlink_to(target)
    return link, target


def test_record_replaces_a_symlink_instead_of_writing_through_it(tmp_path: Path, capsys) -> None:
    link, target = _link(tmp_path, "episode.jsonl")
    assert main(["replay", "--agent", "lqr", "--record", str(link), "--json"]) == 0
    capsys.readouterr()
    assert target.read_text() == "precious\n"
    assert not link.is_symlink() and link.is_file()
    assert len(replay(link)) == 1


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_video_replaces_a_symlink_instead_of_writing_through_it(
    tmp_path: Path, suffix: str
) -> None:
    if suffix == ".mp4":
        pytest.importorskip("imageio_ffmpeg")
    recording = save_episodes(
        [record_agent(cartpole_rl.make_agent("lqr"), max_steps=4)], tmp_path / "e.jsonl"
    )
    link, target = _link(tmp_path, f"video{suffix}")
    assert render_video(recording, link) == link
    assert target.read_text() == "precious\n"
    assert not link.is_symlink() and link.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.jsonl", "target.txt", f"video{suffix}"]


def test_video_flag_replaces_a_symlink(tmp_path: Path, capsys) -> None:
    recording = save_episodes(
        [record_agent(cartpole_rl.make_agent("lqr"), max_steps=4)], tmp_path / "e.jsonl"
    )
    link, target = _link(tmp_path, "video.gif")
    assert main(["replay", str(recording), "--video", str(link), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["frames"] == 5
    assert target.read_text() == "precious\n" and not link.is_symlink()


def test_appending_to_a_symlink_is_refused(tmp_path: Path) -> None:
    episode = record_agent(cartpole_rl.make_agent("lqr"), max_steps=3)
    link, target = _link(tmp_path, "more.jsonl")
    with pytest.raises(RecordingError, match="symbolic link"):
        save_episodes([episode], link, append=True)
    assert target.read_text() == "precious\n"


def test_the_replay_api_imports_no_module_next_to_the_recording(
    tmp_path: Path, monkeypatch
) -> None:
    (tmp_path / "evil_next_door.py").write_text(
        "import pathlib\npathlib.Path(__file__).with_name('marker').write_text('ran')\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))  # as under `python -m`, where it is the cwd
    line = _episode_line()
    for n, (env_id, spec) in enumerate(
        [
            ("evil_next_door:CartPole-v1", None),
            (None, json.dumps({**json.loads(line["env_spec"]), "entry_point": "evil_next_door:E"})),
        ]
    ):
        path = tmp_path / f"r{n}.jsonl"
        path.write_text(json.dumps({**line, "env_id": env_id, "env_spec": spec}) + "\n")
        with pytest.raises(RecordingError, match="evil_next_door"):
            replay(path)
    assert not (tmp_path / "marker").exists()
    assert "evil_next_door" not in sys.modules

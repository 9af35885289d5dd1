"""Keyboard play, driven headless (dummy SDL driver) with scripted and posted key events."""

from __future__ import annotations

import json
import os
import re
import sys

os.environ["SDL_VIDEODRIVER"] = "dummy"
import pygame
import pytest

from cartpole_rl.cli import main
from cartpole_rl.cli.play_cmd import play
from cartpole_rl.wrappers import load_episodes, replay

LINE = re.compile(r"^Trial \d+ \| Score: \d+\.\d \| \d+ steps \| \d+\.\d\ds\.$")


def key(code):
    return pygame.event.Event(pygame.KEYDOWN, key=code)


def scripted(*batches):
    """An events hook returning one batch per step, then nothing."""
    queue = list(batches)
    return lambda: queue.pop(0) if queue else []


def test_arrows_push_enter_restarts_and_trials_replay(tmp_path):
    path = tmp_path / "play.jsonl"
    lines = []
    trials = play(
        fps=1000,
        record=str(path),
        seed=0,
        max_trials=2,
        events=scripted([key(pygame.K_RIGHT)], [], [key(pygame.K_LEFT)]),
        out=lines.append,
    )
    assert [t.number for t in trials] == [1, 2]
    assert all(LINE.match(line) for line in lines), lines
    first, second = load_episodes(path)
    assert first.actions[:3] == [1, 1, 0] and first.seed == 0 and first.terminated
    assert second.seed is None and set(second.actions) == {0}  # no key: pushes left
    assert trials[0].steps == first.steps and trials[0].score == first.total_return
    replay(path)

    restarted = play(
        fps=1000, max_trials=1, events=scripted([], [], [key(pygame.K_RETURN)]), out=lines.append
    )
    assert restarted[0].steps == 3


def test_escape_and_q_quit_through_the_real_event_queue():
    for code in (pygame.K_ESCAPE, pygame.K_q):
        calls = []

        def events(code=code, calls=calls):
            if not calls:
                pygame.event.post(key(code))
            calls.append(1)
            return pygame.event.get()

        assert play(fps=1000, events=events, out=print) == []
        assert len(calls) == 1


def test_cli_play_prints_trial_lines_and_records(tmp_path, capsys):
    path = tmp_path / "cli.jsonl"
    code = main(["play", "--fps", "1000", "--trials", "2", "--seed", "4", "--record", str(path)])
    out = capsys.readouterr().out.splitlines()
    assert code == 0 and len(out) == 2 and all(LINE.match(line) for line in out)
    assert len(load_episodes(path)) == 2
    assert main(["replay", str(path)]) == 0


def test_cli_play_usage_errors(capsys):
    assert main(["play", "--fps", "0"]) == 2
    assert main(["play", "--env", "NoSuchEnv-v0", "--trials", "1"]) == 2
    assert "unknown Gymnasium env id 'NoSuchEnv-v0'" in capsys.readouterr().err  # make_env's


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="windows need DISPLAY on Linux")
def test_cli_play_without_a_display_is_refused_in_one_line(capsys, monkeypatch, tmp_path):
    for name in ("SDL_VIDEODRIVER", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    record = tmp_path / "none.jsonl"
    assert main(["play", "--trials", "1", "--record", str(record)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and not record.exists()
    assert captured.err == (
        "cartpole-rl: error: play needs a window, but DISPLAY is not set (no X11 or Wayland "
        "display): run it in a desktop session (or ssh -X), or set SDL_VIDEODRIVER=dummy to run "
        "it headless.\n"
    )


def test_cli_play_headless_says_so_on_stderr_only(capsys):
    assert os.environ["SDL_VIDEODRIVER"] == "dummy"  # set explicitly, as at the top
    assert main(["play", "--fps", "1000", "--trials", "1", "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["trials"][0]["number"] == 1
    assert captured.err == (
        "play: SDL_VIDEODRIVER=dummy: no window, running headless (the keyboard is not read; "
        "stop with --trials N or Ctrl-C).\n"
    )

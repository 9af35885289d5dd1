"""``cartpole-rl replay``: files and agents, videos, tampered files, usage errors."""

from __future__ import annotations

import json
import os

from PIL import Image

from cartpole_rl.cli import main

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")


def test_replay_an_agent_to_a_gif_and_the_recording_back(tmp_path, capsys):
    gif, record = tmp_path / "lqr.gif", tmp_path / "lqr.jsonl"
    args = ["replay", "--agent", "pid", "--seed", "3", "--env", "cartpole_rl/CartPole-v0"]
    code = main([*args, "--env-arg", "length=0.8", "--record", str(record), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["identical"] and data["episodes"][0]["seed"] == 3
    steps = data["episodes"][0]["steps"]
    assert main(["replay", str(record), "--video", str(gif), "--fps", "50"]) == 0
    captured = capsys.readouterr()
    assert "replayed identically" in captured.out and f"({steps + 1} frames)" in captured.err
    with Image.open(gif) as image:
        assert image.n_frames == steps + 1


def test_a_tampered_file_fails_with_exit_1(tmp_path, capsys):
    record = tmp_path / "run.jsonl"
    assert main(["replay", "--agent", "lqr", "--set", "q_angle=50", "--record", str(record)]) == 0
    data = json.loads(record.read_text())
    data["observations"][7][2] += 0.001
    record.write_text(json.dumps(data) + "\n")
    capsys.readouterr()
    assert main(["replay", str(record)]) == 1
    err = capsys.readouterr().err
    assert "after step 7" in err and "Traceback" not in err


def test_usage_errors_exit_2(tmp_path, capsys):
    record = tmp_path / "x.jsonl"
    assert main(["replay", "--agent", "lqr", "--record", str(record)]) == 0
    for argv in (
        ["replay"],
        ["replay", str(record), "--agent", "lqr"],
        ["replay", str(tmp_path / "missing.jsonl")],
        ["replay", "--agent", "lqrr"],
        ["replay", "--agent", "lqr", "--set", "nope=1"],
        ["replay", "--agent", "lqr", "--video", str(tmp_path / "x.avi")],
        ["replay", str(record), "--set", "kp=1"],
        ["replay", str(record), "--episode", "3"],
        ["replay", "--agent", "lqr", "--env", "cartpole_rl/CartPole-v1", "--env-arg", "tau=-1"],
    ):
        assert main(argv) == 2, argv
    err = capsys.readouterr().err
    assert "did you mean 'lqr'" in err and "Traceback" not in err

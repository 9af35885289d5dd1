"""cartpole_rl.sdl: play's display checks, and SDL's start-up noise held back on success."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from cartpole_rl.errors import UsageError
from cartpole_rl.sdl import NOISE, check_display, check_driver, stderr_without

XDG = b"error: XDG_RUNTIME_DIR is invalid or not set in the environment.\n"


def test_the_noise_is_dropped_when_the_block_succeeds_and_the_rest_is_written_back(capfd):
    with stderr_without(NOISE):
        os.write(2, XDG)  # as C code writes it: past sys.stderr
        os.write(2, b"something else SDL says\n")
    assert capfd.readouterr().err == "something else SDL says\n"


def test_everything_is_written_back_when_the_block_fails(capfd):
    with pytest.raises(RuntimeError, match="no video device"), stderr_without(NOISE):
        os.write(2, XDG)
        raise RuntimeError("no video device")
    assert capfd.readouterr().err == XDG.decode()


@pytest.mark.parametrize(
    ("environ", "platform", "expected"),
    [
        ({"DISPLAY": ":0"}, "linux", None),
        ({"WAYLAND_DISPLAY": "wayland-0"}, "linux", None),
        ({}, "darwin", None),  # macOS and Windows windows need no DISPLAY
        ({}, "win32", None),
        ({"SDL_VIDEODRIVER": "x11"}, "linux", None),  # the user's choice: SDL's to refuse
        ({"SDL_VIDEODRIVER": "dummy"}, "linux", "SDL_VIDEODRIVER=dummy: no window, running "
                                                 "headless"),
        ({"SDL_VIDEODRIVER": "offscreen", "DISPLAY": ":0"}, "linux", "SDL_VIDEODRIVER=offscreen"),
    ],
)  # fmt: skip
def test_check_display(environ, platform, expected):
    note = check_display(environ, platform)
    assert note == expected or (expected is not None and note.startswith(expected))


@pytest.mark.parametrize("environ", [{}, {"DISPLAY": ""}, {"SDL_VIDEODRIVER": " "}])
def test_no_display_is_refused_naming_display_and_the_headless_fix(environ):
    with pytest.raises(UsageError) as caught:
        check_display(environ, "linux")
    assert str(caught.value) == (
        "play needs a window, but DISPLAY is not set (no X11 or Wayland display): run it in a "
        "desktop session (or ssh -X), or set SDL_VIDEODRIVER=dummy to run it headless."
    )


def test_a_fallback_to_a_windowless_driver_is_refused_unless_asked_for():
    with pytest.raises(UsageError, match=r"SDL found no display at DISPLAY=':99' \(it fell back"):
        check_driver("offscreen", {"DISPLAY": ":99"})
    check_driver("offscreen", {"SDL_VIDEODRIVER": "offscreen"})
    check_driver("dummy", {"SDL_VIDEODRIVER": "dummy"})
    check_driver("x11", {"DISPLAY": ":0"})


def test_replay_video_prints_no_sdl_noise_without_xdg_runtime_dir(tmp_path):
    """A real SDL start with no XDG_RUNTIME_DIR and no driver chosen: SDL probes Wayland, and
    libwayland prints its line; the successful command shows none of it."""
    pytest.importorskip("pygame")
    env = {k: v for k, v in os.environ.items() if k not in ("XDG_RUNTIME_DIR", "SDL_VIDEODRIVER")}
    video = tmp_path / "r.gif"
    argv = [
        sys.executable,
        "-m",
        "cartpole_rl",
        "replay",
        "--agent",
        "random",
        "--video",
        str(video),
    ]
    done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    assert "XDG_RUNTIME_DIR" not in done.stderr + done.stdout
    assert re.fullmatch(rf"wrote {re.escape(str(video))} \(\d+ frames\)\n", done.stderr)

"""pygame's SDL display, as ``play`` and frame rendering start it.

- :func:`check_display` and :func:`check_driver`: ``play`` needs a window; without a display
  (none set, or none SDL could open) it is refused in one line naming ``DISPLAY``, and with
  ``SDL_VIDEODRIVER=dummy`` (or ``offscreen``) it runs headless and says so.
- :func:`init_display`: ``pygame.display.init()`` without SDL's ``XDG_RUNTIME_DIR is invalid or
  not set`` line (libwayland's, printed on C's stderr while SDL probes for Wayland); whatever
  else SDL prints is written back, and everything is when the initialisation fails.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
from collections.abc import Iterator, Mapping

from cartpole_rl.errors import UsageError

#: SDL video drivers that open no window
HEADLESS_DRIVERS = ("dummy", "offscreen")

#: platforms whose windows need an X11 or Wayland display
_DISPLAY_PLATFORMS = ("linux", "freebsd", "openbsd", "netbsd")

#: what SDL prints on a successful start that says nothing to the user
NOISE = re.compile(r"XDG_RUNTIME_DIR is invalid or not set")


def check_display(
    environ: Mapping[str, str] = os.environ, platform: str = sys.platform
) -> str | None:
    """Before SDL starts: ``None`` if a window may open, a note if SDL is told to run headless;
    no display at all is a :class:`~cartpole_rl.errors.UsageError` naming ``DISPLAY``.

    Example:
        >>> check_display({"DISPLAY": ":0"}, "linux") is None
        True
        >>> print(check_display({"SDL_VIDEODRIVER": "dummy"}, "linux"))
        SDL_VIDEODRIVER=dummy: no window, running headless (the keyboard is not read; stop with --trials N or Ctrl-C).
        >>> check_display({}, "linux")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: play needs a window, but DISPLAY is not set (no X11 or Wayland display): run it in a desktop session (or ssh -X), or set SDL_VIDEODRIVER=dummy to run it headless.
    """  # noqa: E501
    driver = _asked(environ)
    if driver in HEADLESS_DRIVERS:
        return (
            f"SDL_VIDEODRIVER={driver}: no window, running headless (the keyboard is not read; "
            "stop with --trials N or Ctrl-C)."
        )
    needs_display = platform.startswith(_DISPLAY_PLATFORMS) and not driver
    if needs_display and not environ.get("DISPLAY") and not environ.get("WAYLAND_DISPLAY"):
        raise _no_window("DISPLAY is not set (no X11 or Wayland display)")
    return None


def check_driver(driver: str, environ: Mapping[str, str] = os.environ) -> None:
    """After SDL started on ``driver``: one that opens no window, not asked for (SDL falls
    back to ``offscreen`` when no display answers), is refused naming ``DISPLAY``.

    Example:
        >>> check_driver("x11", {"DISPLAY": ":0"})
        >>> check_driver("offscreen", {"DISPLAY": ":99"})
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: play needs a window, but SDL found no display at DISPLAY=':99' (it fell back to its 'offscreen' driver): run it in a desktop session (or ssh -X), or set SDL_VIDEODRIVER=dummy to run it headless.
    """  # noqa: E501
    if driver in HEADLESS_DRIVERS and _asked(environ) not in HEADLESS_DRIVERS:
        display = environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")
        at = f"at DISPLAY={display!r}" if display else "(DISPLAY is not set)"
        raise _no_window(f"SDL found no display {at} (it fell back to its {driver!r} driver)")


def _asked(environ: Mapping[str, str]) -> str:
    """The video driver ``SDL_VIDEODRIVER`` asks for (``""``: SDL picks)."""
    return environ.get("SDL_VIDEODRIVER", "").strip().lower()


def _no_window(reason: str) -> UsageError:
    return UsageError(
        f"play needs a window, but {reason}: run it in a desktop session (or ssh -X), or set "
        "SDL_VIDEODRIVER=dummy to run it headless."
    )


def init_display() -> None:
    """``pygame.display.init()`` (if pygame is installed and the display is not up yet), with
    SDL's start-up :data:`NOISE` dropped when it succeeds."""
    try:
        import pygame
    except ImportError:  # rendering reports the missing extra itself
        return
    if not pygame.display.get_init():
        with stderr_without(NOISE):
            pygame.display.init()


@contextlib.contextmanager
def stderr_without(noise: re.Pattern[str]) -> Iterator[None]:
    """Hold what is written to file descriptor 2 (C code's stderr too) inside the block; then
    write it back to ``sys.stderr``, less the lines matching ``noise`` if the block succeeded.

    Example:
        >>> import os, re
        >>> with stderr_without(re.compile("noise")):
        ...     _ = os.write(2, b"noise from C\\n")
    """
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no file descriptor 2 to hold
        yield
        return
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        succeeded = False
        try:
            yield
            succeeded = True
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            held.seek(0)
            lines = held.read().decode(errors="replace").splitlines(keepends=True)
            kept = [line for line in lines if not (succeeded and noise.search(line))]
            if kept:
                sys.stderr.write("".join(kept))
                sys.stderr.flush()

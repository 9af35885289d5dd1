"""``cartpole-rl play``: balance the pole yourself (the notebook's "Try to play by yourself!").

Left/Right arrows push the cart (the last one pressed keeps pushing), Enter restarts the
trial, Esc or Q quits. Each finished trial prints a line like
``Trial 1 | Score: 9.0 | 9 steps | 0.96s.``; ``--record FILE`` writes every trial to a
recording that ``cartpole-rl replay FILE`` re-simulates headless. Needs the ``play`` extra
(pygame-ce) and a display: without one (no ``DISPLAY``) it is refused, and with
``SDL_VIDEODRIVER=dummy`` it runs without a window and says so (how the tests drive it,
through :func:`play` and its ``events`` hook).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cartpole_rl.cli._common import (
    at_most,
    check_output_path,
    count,
    non_negative_int,
    parse_assignments,
    print_json,
)
from cartpole_rl.errors import UsageError, missing_extra
from cartpole_rl.sdl import check_display, check_driver, init_display
from cartpole_rl.untrusted import MAX_TRIALS


@dataclass(frozen=True)
class Trial:
    """One finished trial."""

    number: int
    score: float
    steps: int
    seconds: float

    def line(self) -> str:
        """The notebook's line: ``Trial 1 | Score: 9.0 | 9 steps | 0.96s.``."""
        return (
            f"Trial {self.number} | Score: {self.score} | {self.steps} steps | {self.seconds:.2f}s."
        )


def _pygame() -> Any:
    try:
        import pygame
    except ImportError:
        raise missing_extra("pygame-ce", "play") from None
    return pygame


def _play_trial(
    number: int, pygame: Any, env: Any, env_id: str, get_events: Any, screen: list[Any],
    clock: Any, fps: float,
) -> tuple[Trial | None, bool]:  # fmt: skip
    """Trial ``number``, stepped at ``fps`` from the keys: the trial (``None`` if the player
    quit before it ended) and whether the player quit."""
    action, score, steps, restart = 0, 0.0, 0, False
    start = time.perf_counter()
    while True:
        action, restart, quitting = _keys(pygame, get_events(), action, restart)
        if quitting:
            return None, True
        _, reward, terminated, truncated, _ = env.step(action)
        score += float(reward)
        steps += 1
        _show(pygame, screen, np.asarray(env.render()), env_id)
        clock.tick(fps)
        if terminated or truncated or restart:
            return Trial(number, score, steps, time.perf_counter() - start), False


def play(
    env_id: str = "CartPole-v1",
    *,
    fps: float = 10.0,
    record: str | None = None,
    seed: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    max_trials: int | None = None,
    events: Callable[[], list[Any]] | None = None,
    out: Callable[[str], None] = print,
) -> list[Trial]:
    """Play ``env_id`` with the keyboard until Esc/Q (or ``max_trials``); return the trials.

    Args:
        env_id: a Discrete(2)-action env rendering ``rgb_array`` frames (CartPole kinds).
        fps: steps per second.
        record: write every trial to this recording file.
        seed: seed of the first trial (later trials continue its generator).
        env_kwargs: keyword arguments of the env (e.g. physics of ``cartpole_rl/CartPole-v1``).
        max_trials: stop after this many finished trials.
        events: returns the pending pygame events (``pygame.event.get`` by default).
        out: where trial lines go.
    """
    import gymnasium as gym

    from cartpole_rl.evaluation import make_env
    from cartpole_rl.wrappers.recording import RecordEpisodes

    if not fps > 0:
        raise UsageError(f"fps must be > 0, but got {fps=}.")
    pygame = _pygame()
    headless = check_display()  # no display: refused before anything is made
    env: gym.Env = make_env(env_id, render_mode="rgb_array", **(env_kwargs or {}))
    if record:
        env = RecordEpisodes(env, record)
    init_display()  # not pygame.init(): no audio device needed
    get_events = events or pygame.event.get
    trials: list[Trial] = []
    clock = pygame.time.Clock()
    screen: list[Any] = []  # the window, made at the first frame
    quitting = False
    try:
        check_driver(pygame.display.get_driver())
        if headless:
            print(f"play: {headless}", file=sys.stderr)
        env.reset(seed=seed)
        while not quitting and (max_trials is None or len(trials) < max_trials):
            if trials:
                env.reset()
            number = len(trials) + 1
            trial, quitting = _play_trial(
                number, pygame, env, env_id, get_events, screen, clock, fps
            )
            if trial is not None:
                trials.append(trial)
                out(trial.line())
    finally:
        env.close()
        pygame.display.quit()
    return trials


def _keys(pygame: Any, events: list[Any], action: int, restart: bool) -> tuple[int, bool, bool]:
    """``(action, restart, quitting)`` after the pending key events."""
    quitting = False
    for event in events:
        if event.type == pygame.QUIT:
            quitting = True
        elif event.type == pygame.KEYDOWN:
            if event.key in (pygame.K_ESCAPE, pygame.K_q):
                quitting = True
            elif event.key == pygame.K_LEFT:
                action = 0
            elif event.key == pygame.K_RIGHT:
                action = 1
            elif event.key in (pygame.K_RETURN, pygame.K_KP_ENTER):
                restart = True
    return action, restart, quitting


def _show(pygame: Any, screen: list[Any], frame: np.ndarray, env_id: str) -> None:
    """Draw ``frame``, opening the window (kept in ``screen``) at the first one."""
    if not screen:
        screen.append(pygame.display.set_mode((frame.shape[1], frame.shape[0])))
        pygame.display.set_caption(f"{env_id}: arrows push, Enter restarts, Esc quits")
    screen[0].blit(pygame.surfarray.make_surface(frame.swapaxes(0, 1)), (0, 0))
    pygame.display.flip()


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "play",
        help="play CartPole with the arrow keys (Enter restarts, Esc/Q quits)",
        description="Left/Right push the cart, Enter restarts, Esc or Q quits; one line per "
        "trial. Needs the play extra (pygame-ce) and a display (with SDL_VIDEODRIVER=dummy it "
        "runs headless, without a window).",
    )
    parser.add_argument("--env", default="CartPole-v1", help="env id (CartPole-v1)")
    parser.add_argument(
        "--env-arg",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="env keyword argument, e.g. --env-arg length=1.0 (repeatable)",
    )
    parser.add_argument("--fps", type=float, default=10.0, help="steps per second (10)")
    parser.add_argument("--seed", type=non_negative_int, help="seed of the first trial")
    parser.add_argument("--record", metavar="FILE", help="record every trial to FILE (.jsonl)")
    parser.add_argument(
        "--trials",
        type=count(MAX_TRIALS, minimum=0),
        help=f"stop after this many trials ({at_most(MAX_TRIALS)})",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object at the end")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if not args.fps > 0:
        raise UsageError(f"--fps must be > 0, but got {args.fps}.")
    check_output_path("--record", args.record)
    trials = play(
        args.env,
        fps=args.fps,
        record=args.record,
        seed=args.seed,
        env_kwargs=parse_assignments(args.env_arg),
        max_trials=args.trials or None,
        out=(lambda line: None) if args.json else print,
    )
    if args.json:
        print_json(
            {
                "env": args.env,
                "trials": [t.__dict__ for t in trials],
                "record": args.record,
            }
        )
    return 0

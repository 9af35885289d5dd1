"""``cartpole-rl replay``: re-simulate a recording (or an agent's seeded episode), headless.

``cartpole-rl replay FILE --video out.gif`` checks that FILE's episodes reproduce exactly
(exit 1 if not) and renders them; ``cartpole-rl replay --agent lqr --seed 3 --video lqr.gif``
records one episode of an agent first (``--record`` keeps it as a file).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from cartpole_rl.cli._common import (
    add_set_argument,
    check_output_path,
    non_negative_int,
    parse_assignments,
    print_json,
)
from cartpole_rl.errors import UsageError


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "replay",
        help="replay a recorded episode file (or an agent's episode), optionally to a video",
        description="Re-simulates each episode from its seed and actions and fails if the "
        "observations differ from the recording. Renders without a screen.",
    )
    parser.add_argument("file", nargs="?", help="recording (.jsonl) written by RecordEpisodes")
    parser.add_argument("--agent", help="record one episode of this agent instead of a FILE")
    parser.add_argument("--seed", type=non_negative_int, default=0, help="episode seed (0)")
    parser.add_argument("--env", default="CartPole-v1", help="env id for --agent (CartPole-v1)")
    parser.add_argument(
        "--env-arg",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="env keyword argument for --agent, e.g. --env-arg length=1.0 (repeatable)",
    )
    add_set_argument(parser)
    parser.add_argument("--episode", type=int, help="only this episode of FILE (an index)")
    parser.add_argument("--video", metavar="PATH", help="write a .gif (Pillow) or .mp4 video")
    parser.add_argument("--fps", type=float, help="video frames per second (the env's, 50)")
    parser.add_argument("--no-overlay", action="store_true", help="no step/return text")
    parser.add_argument("--record", metavar="PATH", help="with --agent: save the episode here")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(run=run)


def _source(args: argparse.Namespace) -> tuple[Any, str]:
    from cartpole_rl.wrappers.recording import save_episodes

    if bool(args.file) == bool(args.agent):
        raise UsageError("replay needs a FILE or --agent NAME (not both).")
    if args.file:
        if args.set or args.env_arg or args.record:
            raise UsageError("--set, --env-arg and --record apply to --agent, not to a FILE.")
        if not Path(args.file).exists():  # a directory: the reader's own refusal
            raise UsageError(f"no such recording file: {args.file!r}.")
        return args.file, args.file
    from cartpole_rl.agents import make_agent
    from cartpole_rl.wrappers.replay import record_agent

    agent = make_agent(args.agent, **parse_assignments(args.set))
    episode = record_agent(
        agent, args.env, seed=args.seed, env_kwargs=parse_assignments(args.env_arg)
    )
    if args.record:
        save_episodes([episode], args.record)
        return args.record, args.record
    return episode, f"{args.agent} on {args.env} (seed {args.seed})"


def run(args: argparse.Namespace) -> int:
    from cartpole_rl.wrappers.replay import render_video, replay

    if args.video and Path(args.video).suffix.lower() not in (".gif", ".mp4"):
        raise UsageError(f"--video files end in .gif or .mp4, but got {args.video!r}.")
    if args.fps is not None and not args.fps > 0:
        raise UsageError(f"--fps must be > 0, but got {args.fps}.")
    check_output_path("--video", args.video)
    check_output_path("--record", args.record)
    source, name = _source(args)
    episodes = replay(source, episode=args.episode)
    video = None
    if args.video:
        video = render_video(episodes, args.video, fps=args.fps, overlay=not args.no_overlay)
    records = [
        {
            "env": e.env_id,
            "seed": e.seed,
            "steps": e.steps,
            "return": e.total_return,
            "terminated": e.terminated,
            "truncated": e.truncated,
        }
        for e in episodes
    ]
    if args.json:
        print_json(
            {
                "source": name,
                "identical": True,
                "episodes": records,
                "video": None if video is None else str(video),
                "frames": sum(e.steps + 1 for e in episodes) if video else None,
            }
        )
        return 0
    for number, record in enumerate(records):
        print(
            f"episode {number}: {record['env']} seed {record['seed']} | {record['steps']} steps "
            f"| return {record['return']:g} | replayed identically"
        )
    if video is not None:
        frames = sum(e.steps + 1 for e in episodes)
        print(f"wrote {video} ({frames} frames)", file=sys.stderr)
    return 0

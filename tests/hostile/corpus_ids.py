"""Env ids, entry points and wrappers that name a module: recordings, sweep files, plans, run
files and ``--env`` flags that would make ``gym.make`` import code.

Every payload sits next to its input as ``evil.py``, a module that creates ``marker`` when it
is imported (``python -m cartpole_rl`` puts the working directory on ``sys.path``, so a
``evil:CartPole-v1`` id would import it); ``antigravity`` and ``this`` are standard-library
modules that act on import (a browser, the Zen of Python on stdout). Each case must be refused
in one line, exit 1 or 2, with the marker absent.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hostile.runner import Case

MARKER = "marker"
EVIL = f"""\
import pathlib

pathlib.Path(__file__).with_name({MARKER!r}).write_text("imported")
from gymnasium.envs.classic_control.cartpole import CartPoleEnv as Env  # noqa: E402
Wrapper = Env
"""
#: a module-prefixed id for each payload
IDS = {
    "evil": "evil:CartPole-v1",
    "antigravity": "antigravity:CartPole-v1",
    "this": "this:CartPole-v1",
}


def _episode() -> dict[str, Any]:
    """One short legitimate recording line (lqr on CartPole-v1, seed 0, 5 steps)."""
    import cartpole_rl
    from cartpole_rl.wrappers import record_agent

    episode = record_agent(cartpole_rl.make_agent("lqr"), "CartPole-v1", seed=0, max_steps=5)
    return episode.to_dict()


def _with_spec(episode: dict[str, Any], **changes: Any) -> dict[str, Any]:
    spec = {**json.loads(episode["env_spec"]), **changes}
    return {
        **episode,
        "env_spec": json.dumps(spec),
        "env_id": spec["id"],
        "env_kwargs": spec["kwargs"],
    }


def _wrapper(entry_point: str, **kwargs: Any) -> list[dict[str, Any]]:
    return [{"name": entry_point.rpartition(":")[2], "entry_point": entry_point, "kwargs": kwargs}]


def _recordings(episode: dict[str, Any]) -> dict[str, tuple[dict[str, Any], str]]:
    """name -> (recording line, the fragment its refusal names)."""
    cases = {
        f"recording-env-id-{name}": ({**episode, "env_spec": None, "env_id": env_id}, env_id)
        for name, env_id in IDS.items()
    }
    cases.update(
        {
            "recording-spec-id-module": (
                {**_with_spec(episode, id=IDS["evil"]), "env_id": None},
                IDS["evil"],
            ),
            "recording-spec-entry-point": (_with_spec(episode, entry_point="evil:Env"), "evil:Env"),
            "recording-spec-entry-point-this": (
                _with_spec(episode, entry_point="this:Env"),
                "this:Env",
            ),
            "recording-spec-wrapper-module": (
                _with_spec(episode, additional_wrappers=_wrapper("evil:Wrapper")),
                "evil:Wrapper",
            ),
            "recording-spec-wrapper-monitor": (
                _with_spec(
                    episode,
                    additional_wrappers=_wrapper(
                        "stable_baselines3.common.monitor:Monitor", filename=f"{MARKER}/run"
                    ),
                ),
                "Monitor",
            ),
            "recording-wrapper-kwarg-path": (
                _with_spec(
                    episode,
                    additional_wrappers=_wrapper(
                        "cartpole_rl.wrappers.solved:SolvedCheck", threshold=f"../{MARKER}"
                    ),
                ),
                "threshold",
            ),
            "recording-env-kwarg-unknown": (
                {**episode, "env_spec": None, "env_kwargs": {"render_mode": "human"}},
                "render_mode",
            ),
        }
    )
    return cases


def write_cases(directory: Path) -> list[Case]:
    """Write ``evil.py`` and every input into ``directory``; return the cases."""
    (directory / "evil.py").write_text(EVIL)
    cases = []
    for name, (line, names) in _recordings(_episode()).items():
        (directory / f"{name}.jsonl").write_text(json.dumps(line) + "\n")
        cases.append(Case(name, ("replay", f"{name}.jsonl", "--json"), names=names, marker=MARKER))
    for name, env_id in IDS.items():
        (directory / f"sweep-{name}.yaml").write_text(
            f"env: {env_id!r}\ntrials: 1\nagents:\n  lqr: {{}}\n"
        )
        (directory / f"plan-{name}.yaml").write_text(
            f"agents: [lqr]\nenvs: [{env_id!r}]\nseeds: 1\n"
        )
        (directory / f"run-{name}.yaml").write_text(f"agent: lqr\nenv: {env_id!r}\n")
        files = [
            ("sweep-file", ("sweep", f"sweep-{name}.yaml", "--storage", "j.log")),
            ("plan-file", ("benchmark", f"plan-{name}.yaml", "--json")),
            ("run-file", ("evaluate", "--config", f"run-{name}.yaml", "--json")),
        ]
        cases += [Case(f"{kind}-{name}", args, names=env_id, marker=MARKER) for kind, args in files]
    (directory / "plan-mapping.yaml").write_text(
        f"agents: [lqr]\nenvs:\n  - {{id: {IDS['evil']!r}, label: nice}}\nseeds: 1\n"
    )
    cases.append(
        Case(
            "plan-file-mapping",
            ("benchmark", "plan-mapping.yaml"),
            names=IDS["evil"],
            marker=MARKER,
        )
    )
    cases.append(
        Case(
            "run-file-train",
            ("train", "--config", "run-evil.yaml"),
            names=IDS["evil"],
            marker=MARKER,
        )
    )
    flags = {
        "evaluate": ("evaluate", "lqr", "--json"),
        "train": ("train", "cem", "--episodes", "1", "--json"),
        "robustness": ("robustness", "lqr", "--json"),
        "sweep": ("sweep", "--agent", "lqr", "--trials", "1", "--storage", "j.log", "--json"),
        "replay": ("replay", "--agent", "lqr", "--json"),
        "play": ("play", "--trials", "1", "--json"),
    }
    for command, args in flags.items():
        for name in ("evil", "this"):
            cases.append(
                Case(
                    f"flag-{command}-{name}",
                    (*args, "--env", IDS[name]),
                    names=IDS[name],
                    marker=MARKER,
                )
            )
    return cases

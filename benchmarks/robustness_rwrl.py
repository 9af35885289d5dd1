"""Every controller and the trained agents under RWRL's combined challenges (``rwrl-easy``,
``-medium``, ``-hard``), on held-out episodes, as a user runs it; JSON and a markdown table.

1. Trains, as README's robustness table does (seed 0, default budgets, stopping once solved):
   ``q-learning``, ``sb3-ppo``, ``sb3-ppo --perturb packer-random`` and ``sb3-ppo --perturb
   rwrl-easy`` (the last under the challenge itself, its reward delay included), each saved
   (``cartpole-rl train AGENT [--perturb P] --save FILE --json``).
2. ``cartpole-rl robustness CONTROLLERS --presets nominal,rwrl-easy,rwrl-medium,rwrl-hard
   --seed 1000 --json`` (100 episodes from seed 1000: episodes no agent was tuned on), then
   the trained ones with ``--load AGENT=FILE``, one process each.
3. What costs the most in ``rwrl-easy``: the same episodes with one part of it changed
   (:data:`ABLATIONS`), for ``lqg``, ``lqr``, ``bang-angle-velocity`` and ``pid``.

Every process runs on one core (one thread for BLAS, numba and torch). Writes ``OUT.json``
and ``OUT.md``.

    python benchmarks/robustness_rwrl.py [--out benchmarks/results/robustness/rwrl]
        [--models DIR] [--episodes 100] [--seed 1000]
"""

from __future__ import annotations

import os

ONE_CORE = {
    "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}  # fmt: skip
os.environ.update(ONE_CORE)  # this process too (the ablation), before numpy is imported

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from cartpole_rl import Perturbation, evaluate, list_agents, make_agent  # noqa: E402

PRESETS = ("nominal", "rwrl-easy", "rwrl-medium", "rwrl-hard")
#: (label, agent, train flags, file); every one with seed 0 and the agent's default budget
TRAINED = (
    ("q-learning", "q-learning", [], "q-learning.npz"),
    ("sb3-ppo", "sb3-ppo", [], "sb3-ppo.zip"),
    ("sb3-ppo, trained --perturb packer-random", "sb3-ppo", ["--perturb", "packer-random"],
     "sb3-ppo-packer-random.zip"),
    ("sb3-ppo, trained --perturb rwrl-easy", "sb3-ppo", ["--perturb", "rwrl-easy"],
     "sb3-ppo-rwrl-easy.zip"),
)  # fmt: skip
#: rwrl-easy with one part changed: what each part costs. For an agent without memory, an
#: observation delay and an action delay add up (it acts at t on the observation of t - k1 - k2):
#: the loop's latency is what counts, 6 steps here
ABLATIONS: dict[str, dict[str, Any]] = {
    "rwrl-easy": {},
    "latency in seconds (obs 2 + action 1 steps: RWRL's 60 ms)": {
        "obs_delay": 2,
        "action_delay": 1,
    },
    "no delays": {"obs_delay": 0, "action_delay": 0},
    "no observation noise": {"obs_noise": 0.0},
    "no action noise": {"action_noise": 0.0},
    "no dropped or stuck values": {"dropped_obs": 0.0, "stuck_obs": 0.0},
    "no pole range": {"ranges": {"length": None}, "masspole_with_length": False},
}


def cli(args: list[str]) -> dict[str, Any]:
    """``cartpole-rl ARGS`` (``--json``) in a fresh process on one core -> its JSON object."""
    script = shutil.which("cartpole-rl")
    start = [script] if script else [sys.executable, "-m", "cartpole_rl"]
    done = subprocess.run(
        [*start, *args], check=True, capture_output=True, text=True, env={**os.environ, **ONE_CORE}
    )
    return json.loads(done.stdout)


def train(models: Path) -> list[dict[str, Any]]:
    """Train and save every :data:`TRAINED` agent -> what each training reported."""
    out = []
    for label, agent, flags, name in TRAINED:
        path = models / name
        command = ["train", agent, "--seed", "0", *flags, "--save", str(path)]
        start = time.perf_counter()
        data = cli([*command, "--json"])
        out.append({
            "label": label, "agent": agent, "path": str(path), "file": f"MODELS/{name}",
            "command": "cartpole-rl " + " ".join(command).replace(str(models), "MODELS"),
            "process_s": round(time.perf_counter() - start, 1),
            "solved": data["solved"], "episodes_to_solve": data["episodes_to_solve"],
            "train_episodes": data["train_episodes"], "train_timesteps": data["train_timesteps"],
        })  # fmt: skip
        print(f"trained {label}: {out[-1]}", file=sys.stderr)
    return out


def robustness(agents: list[str], load: str | None, episodes: int, seed: int) -> dict[str, Any]:
    """One ``cartpole-rl robustness`` run (of one saved agent with ``load``) -> its JSON and
    the command (the models' directory written ``MODELS``)."""
    presets = ["--presets", ",".join(PRESETS)]
    count = ["--episodes", str(episodes), "--seed", str(seed)]
    command = ["robustness", *agents, *presets, *count, *(["--load", load] if load else [])]
    data = cli([*command, "--json"])
    if load is not None:
        shown = f"MODELS/{Path(load).name}"
        command[-1] = shown
        for record in data["results"]:
            record["load"] = shown
    data["command"] = "cartpole-rl " + " ".join(command)
    return data


def ablation(agents: list[str], episodes: int, seed: int) -> dict[str, dict[str, float]]:
    """Mean return of each agent on rwrl-easy with one part changed (:data:`ABLATIONS`)."""
    easy = Perturbation.preset("rwrl-easy")
    return {
        agent: {
            name: evaluate(
                make_agent(agent),
                "CartPole-v1",
                episodes,
                seed,
                perturbation=easy.replace(**changes) if changes else easy,
            ).mean_return
            for name, changes in ABLATIONS.items()
        }
        for agent in agents
    }


def markdown(report: dict[str, Any]) -> str:
    """The tables of ``report``: mean return +- std per agent and preset, then the ablation."""
    head = f"| agent | {' | '.join(PRESETS)} |\n|---|{'---|' * len(PRESETS)}\n"
    rows = []
    labels = {item["file"]: item["label"] for item in report["trained"]}
    for run in report["runs"]:
        cells: dict[str, dict[str, str]] = {}
        for r in run["results"]:
            name = labels.get(r["load"], r["agent"])
            cells.setdefault(name, {})[r["preset"]] = (
                f"{r['mean_return']:.1f} +- {r['std_return']:.1f}"
            )
        rows += [f"| {name} | {' | '.join(c[p] for p in PRESETS)} |" for name, c in cells.items()]
    table = head + "\n".join(rows)
    parts = [
        f"CartPole-v1, {report['episodes']} episodes from seed {report['seed']} (held out), "
        "mean return +- std:\n",
        table,
        "\n\nThe commands:\n",
        *(f"- `{run['command']}`" for run in report["runs"]),
        "\n\nThe trained agents (seed 0, default budget, stop once solved):\n",
        *(
            f"- {t['label']}: `{t['command']}` (solved: {t['solved']}, after "
            f"{t['train_timesteps']} timesteps, {t['train_episodes']} episodes)"
            for t in report["trained"]
        ),
        "\n\n`rwrl-easy` with one part changed (mean return, same episodes):\n",
    ]
    names = list(ABLATIONS)
    parts.append(f"| agent | {' | '.join(names)} |\n|---|{'---|' * len(names)}")
    for agent, values in report["ablation"].items():
        parts.append(f"| {agent} | {' | '.join(f'{values[n]:.1f}' for n in names)} |")
    return "\n".join(parts) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/robustness/rwrl")
    parser.add_argument("--models", help="where the trained agents go (default: a temp dir)")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1000)
    args = parser.parse_args()
    controllers = [spec.name for spec in list_agents("controller")]
    with tempfile.TemporaryDirectory() as tmp:
        models = Path(args.models or tmp)
        models.mkdir(parents=True, exist_ok=True)
        trained = train(models)
        runs = [robustness(controllers, None, args.episodes, args.seed)]
        for item in trained:
            runs.append(robustness([item["agent"]], item.pop("path"), args.episodes, args.seed))
    report = {
        "env": "CartPole-v1", "episodes": args.episodes, "seed": args.seed,
        "presets": {p: Perturbation.preset(p).to_dict() for p in PRESETS},
        "trained": trained, "runs": runs,
        "ablation": ablation(["lqg", "lqr", "bang-angle-velocity", "pid"], args.episodes,
                             args.seed),
    }  # fmt: skip
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(report, indent=2) + "\n")
    out.with_suffix(".md").write_text(markdown(report))
    print(markdown(report))


if __name__ == "__main__":
    main()

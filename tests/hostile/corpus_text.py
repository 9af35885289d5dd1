"""Hostile text: YAML and JSON bombs, deep nesting, duplicate keys, huge counts, FIFOs, devices.

Every case is refused with exit 2 and one line, within a second or so and a few dozen MB:
"billion laughs" YAML (a few hundred bytes that expand to ~10**9 values) in each place a file
is read (a sweep file's ``trials``, ``study``, ``agents.*.fixed.*``, ``eval.episodes``; a
plan's ``seeds``, ``description``, ``params``, ``kwargs``; a run file's ``params``; a
``--set`` value), nesting a million levels deep, a key given twice, a number of 5,000 digits,
counts of 10**9 and more in flags and files, and inputs that never end or never start: a FIFO
no one writes, ``/dev/zero``, a directory, a file past the size limit, an endless stdin.
"""

from __future__ import annotations

import os
from pathlib import Path

from hostile.runner import Case

#: levels of the bomb: 9 ** 10 ~ 3.5e9 values from ~600 bytes
LEVELS = 10
BIG = 10**12


def laughs(key_path: str) -> str:
    """A YAML document whose ``key_path`` (``a.b.c``) holds a billion-laughs value."""
    lines = ["_0: &l0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for n in range(1, LEVELS):
        lines.append(f"_{n}: &l{n} [" + ", ".join([f"*l{n - 1}"] * 9) + "]")
    value = f"*l{LEVELS - 1}"
    keys = key_path.split(".")
    nested = value
    for key in reversed(keys[1:]):
        nested = "{" + f"{key}: {nested}" + "}"
    lines.append(f"{keys[0]}: {nested}")
    return "\n".join(lines) + "\n"


def _sweep(extra: str = "") -> str:
    return "trials: 1\nagents:\n  lqr: {}\n" + extra


def _plan(extra: dict[str, str] | None = None) -> str:
    fields = {
        "name": "p",
        "seeds": "2",
        "envs": "[CartPole-v1]",
        "agents": "[lqr]",
        "eval": "{episodes: 2}",
    }
    fields.update(extra or {})
    return "".join(f"{key}: {value}\n" for key, value in fields.items())


def _inline_laughs() -> str:
    """A flow-style billion-laughs value, its anchors defined inside it: a list of ten lists,
    each the previous one nine times (the last ~3.5e9 ``lol``)."""
    parts = ["&l0 [" + ", ".join(["lol"] * 9) + "]"]
    for n in range(1, LEVELS):
        parts.append(f"&l{n} [" + ", ".join([f"*l{n - 1}"] * 9) + "]")
    return "[" + ", ".join(parts) + "]"


def _files(directory: Path) -> None:
    """Write every file the cases read."""
    bomb = _inline_laughs()
    texts = {
        # sweep files: the bomb in each value a sweep file has
        "laughs-trials.yaml": f"trials: {bomb}\nagents: [lqr]\n",
        "laughs-study.yaml": _sweep(f"study: {bomb}\n"),
        "laughs-fixed.yaml": f"trials: 1\nagents:\n  lqr: {{fixed: {{q_x: {bomb}}}}}\n",
        "laughs-episodes.yaml": _sweep(f"eval: {{episodes: {bomb}}}\n"),
        "laughs-top.yaml": laughs("agents"),
        # plans
        "laughs-seeds.plan.yaml": _plan({"seeds": bomb}),
        "laughs-description.plan.yaml": _plan({"description": bomb}),
        "laughs-params.plan.yaml": _plan({"agents": f"[{{agent: lqr, params: {{q_x: {bomb}}}}}]"}),
        "laughs-kwargs.plan.yaml": _plan(
            {"envs": f"[{{id: CartPole-v1, kwargs: {{length: {bomb}}}}}]"}
        ),
        # run files
        "laughs-params.run.yaml": f"agent: lqr\nparams: {{q_x: {bomb}}}\n",
        "laughs-env-kwargs.run.yaml": f"agent: lqr\nenv_kwargs: {{length: {bomb}}}\n",
        # recursion, depth, duplicates, numbers
        "recursive.yaml": "trials: &a [*a]\nagents: [lqr]\n",
        "deep.yaml": "trials: 1\nagents: " + "[" * 200_000 + "\n",
        "deep-map.run.yaml": "agent: lqr\nparams:\n"
        + "".join(" " * (2 * n) + f"k{n}:\n" for n in range(1, 200)),
        "duplicate.yaml": "trials: 1\nagents: [lqr]\ntrials: 2\n",
        "duplicate.run.yaml": "agent: lqr\nparams: {r: 1.0, r: 2.0}\n",
        "long-int.yaml": "trials: " + "9" * 5000 + "\nagents: [lqr]\n",
        "sexagesimal.yaml": "trials: " + ":".join(["1"] * 200_000) + "\nagents: [lqr]\n",
        "many-values.yaml": "trials: 1\nagents: [lqr]\nstudy:\n" + "  - x\n" * 150_000,
        # huge counts in files
        "huge-trials.yaml": f"trials: {BIG}\nagents: [lqr]\n",
        "huge-episodes.yaml": _sweep(f"eval: {{episodes: {BIG}}}\n"),
        "huge-workers.yaml": _sweep(f"workers: {BIG}\n"),
        "huge-trial-seeds.yaml": _sweep(f"trial_seeds: {BIG}\n"),
        "huge-seeds.plan.yaml": _plan({"seeds": "{start: 0, count: 1000000000}"}),
        "huge-seed-count.plan.yaml": _plan({"seeds": "1000000000"}),
        "huge-agent-seeds.plan.yaml": _plan(
            {"agents": "[{agent: lqr, seeds: {start: 5, count: 1000000000}}]"}
        ),
        "huge-resamples.plan.yaml": _plan({"bootstrap": f"{{resamples: {BIG}}}"}),
        "huge-episodes.run.yaml": f"agent: lqr\neval: {{episodes: {BIG}}}\n",
        "huge-budget.run.yaml": f"agent: cem\nbudget: {BIG}\n",
        # JSON
        "deep.json": "[" * 500_000 + "]" * 500_000,
        "duplicate.json": '{"q_x": 1.0, "q_x": 2.0}',
        "long-int.json": '{"q_x": ' + "9" * 5000 + "}",
    }
    for name, text in texts.items():
        (directory / name).write_text(text)
    with open(directory / "big.json", "wb") as file:  # past the size limit, valid JSON
        file.write(b'{"q_x": "' + b"x" * (3 * 1024**2) + b'"}')
    (directory / "a-directory.yaml").mkdir(exist_ok=True)
    fifo = directory / "fifo.yaml"
    if not fifo.exists():
        os.mkfifo(fifo)


def _flag_cases() -> list[Case]:
    """Counts in flags, far past what fits in memory."""
    huge = str(10**9)
    sweep = ("sweep", "--agent", "lqr")
    flags = [
        ("evaluate-episodes", ("evaluate", "lqr", "--episodes", huge), "--episodes"),
        ("robustness-episodes", ("robustness", "lqr", "--episodes", huge), "--episodes"),
        ("train-episodes", ("train", "cem", "--episodes", str(BIG)), "--episodes"),
        ("train-timesteps", ("train", "sb3-ppo", "--timesteps", str(BIG)), "--timesteps"),
        ("train-eval-every", ("train", "cem", "--eval-every", str(BIG)), "--eval-every"),
        ("train-eval-episodes", ("train", "cem", "--eval-episodes", huge), "--eval-episodes"),
        ("sweep-trials", (*sweep, "--trials", str(BIG)), "--trials"),
        ("sweep-workers", (*sweep, "--workers", huge), "--workers"),
        ("sweep-batch", (*sweep, "--batch", huge), "--batch"),
        ("sweep-episodes", (*sweep, "--episodes", huge), "--episodes"),
        ("sweep-trial-seeds", (*sweep, "--trial-seeds", huge), "--trial-seeds"),
        ("sweep-robust-episodes", (*sweep, "--robust-episodes", huge), "--robust"),
        ("benchmark-workers", ("benchmark", "quick", "--workers", huge), "--workers"),
        ("play-trials", ("play", "--trials", huge), "--trials"),
        ("grid-points", ("robustness", "lqr", "--grid", f"length=0.5:2:{huge}"), "--grid"),
        (
            "grid-row-episodes",
            ("robustness", "lqr", "--grid", "length=0.5:2:1000", "--episodes", "100000"),
            "--grid",
        ),
        ("long-int-flag", ("evaluate", "lqr", "--episodes", "9" * 5000), "--episodes"),
    ]
    return [Case(f"flag-{name}", args, names=names, codes=(2,)) for name, args, names in flags]


def _file_cases() -> list[Case]:
    sweeps = [
        "laughs-trials", "laughs-study", "laughs-fixed", "laughs-episodes", "laughs-top",
        "recursive", "deep", "duplicate", "long-int", "sexagesimal", "many-values",
        "huge-trials", "huge-episodes", "huge-workers", "huge-trial-seeds",
    ]  # fmt: skip
    plans = [
        "laughs-seeds", "laughs-description", "laughs-params", "laughs-kwargs", "huge-seeds",
        "huge-seed-count", "huge-agent-seeds", "huge-resamples",
    ]  # fmt: skip
    runs = [
        "laughs-params", "laughs-env-kwargs", "deep-map", "duplicate", "huge-episodes",
        "huge-budget",
    ]  # fmt: skip
    cases = [Case(f"sweep-{n}", ("sweep", f"{n}.yaml"), names=f"{n}.yaml") for n in sweeps]
    cases += [
        Case(f"plan-{n}", ("benchmark", f"{n}.plan.yaml", "--no-run"), names=f"{n}.plan.yaml")
        for n in plans
    ]
    cases += [
        Case(f"run-{n}", ("evaluate", "--config", f"{n}.run.yaml"), names=f"{n}.run.yaml")
        for n in runs
    ]
    cases += [
        Case(f"train-config-{n}", ("train", "--config", f"{n}.run.yaml"), names=f"{n}.run.yaml")
        for n in ("laughs-params", "huge-budget")
    ]
    return [Case(c.name, c.args, names=c.names, codes=(2,)) for c in cases]


def _params_cases() -> list[Case]:
    """``--params`` (inline, ``@FILE``, ``-``) and ``--set``."""
    deep = "[" * 60_000 + "]" * 60_000  # within one argument's 128 KiB
    flow_bomb = _inline_laughs()
    cases = [
        Case("params-deep-inline", ("evaluate", "lqr", "--params", deep), names="nested"),
        Case("params-deep-file", ("evaluate", "lqr", "--params", "@deep.json"), names="nested"),
        Case(
            "params-duplicate",
            ("evaluate", "lqr", "--params", '{"r": 1, "r": 2}'),
            names="'r' given twice",
        ),
        Case(
            "params-duplicate-file",
            ("evaluate", "lqr", "--params", "@duplicate.json"),
            names="'q_x' given twice",
        ),
        Case("params-long-int", ("evaluate", "lqr", "--params", "@long-int.json"), names="JSON"),
        Case("params-big-file", ("evaluate", "lqr", "--params", "@big.json"), names="bytes"),
        Case("params-fifo", ("evaluate", "lqr", "--params", "@fifo.yaml"), names="FIFO"),
        Case("params-dev-zero", ("evaluate", "lqr", "--params", "@/dev/zero"), names="device"),
        Case("params-directory", ("evaluate", "lqr", "--params", "@a-directory.yaml")),
        Case(
            "params-stdin-endless",
            ("evaluate", "lqr", "--params", "-"),
            stdin=b"\0" * (4 * 1024**2),
            names="bytes",
        ),
        Case(
            "params-stdin-deep",
            ("evaluate", "lqr", "--params", "-"),
            stdin=b"[" * 500_000,
            names="nested",
        ),
        # a --set value past a YAML limit is its text (as any value that is not YAML)
        Case("set-laughs", ("evaluate", "lqr", "--set", f"q_x={flow_bomb}"), names="'q_x'"),
        Case("set-deep", ("evaluate", "lqr", "--set", "q_x=" + "[" * 100_000), names="'q_x'"),
    ]
    return [Case(c.name, c.args, stdin=c.stdin, names=c.names, codes=(2,)) for c in cases]


def _input_cases() -> list[Case]:
    """Inputs that never end or never start, for each text file a command reads."""
    cases = []
    for target, names in (("fifo.yaml", "FIFO"), ("/dev/zero", "device"),
                          ("a-directory.yaml", "directory"), ("big.json", "bytes")):  # fmt: skip
        label = Path(target).stem
        cases += [
            Case(f"config-{label}", ("evaluate", "--config", target), names=names, codes=(2,)),
            Case(f"train-{label}", ("train", "--config", target), names=names, codes=(2,)),
            Case(f"sweep-file-{label}", ("sweep", target), names=names, codes=(2,)),
            Case(f"plan-{label}", ("benchmark", target, "--no-run"), names=names, codes=(2,)),
        ]
    return cases


def write_cases(directory: Path) -> list[Case]:
    """Write the files into ``directory``; every case of this corpus."""
    _files(directory)
    return _flag_cases() + _file_cases() + _params_cases() + _input_cases()

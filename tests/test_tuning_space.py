"""Search spaces from the registry, sweep-file validation and run configs."""

from __future__ import annotations

import math
import re

import optuna
import pytest

from cartpole_rl.errors import UsageError
from cartpole_rl.runs import EvalSpec, RunSpec
from cartpole_rl.spaces import FloatRange
from cartpole_rl.tuning.space import StudySpace
from cartpole_rl.tuning.sweepfile import load_sweep_file, parse_objectives, parse_sweep


def _sample(space: StudySpace, n: int = 20, seed: int = 0) -> list[tuple[str, dict]]:
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=seed))
    out = []
    for _ in range(n):
        trial = study.ask()
        out.append((space.sample(trial), trial.params))
        study.tell(trial, 0.0)
    return out


def test_joint_space_samples_agent_first_and_prefixes_params() -> None:
    space = StudySpace.build(["pid", "lqr"])
    for (agent, params), trial_params in _sample(space):
        assert trial_params["agent"] == agent
        assert {k for k in trial_params if k != "agent"} == {f"{agent}.{k}" for k in params}
        assert space.params_from_trial(agent, trial_params) == params


def test_single_agent_space_keeps_plain_names_and_fixed_params() -> None:
    space = StudySpace.build(["lqr"], fixed={"lqr": {"r": 2.0}})
    for (agent, params), trial_params in _sample(space, 5):
        assert agent == "lqr" and params["r"] == 2.0
        assert "r" not in trial_params and "q_angle" in trial_params


def test_space_override_replaces_the_registry_entry() -> None:
    space = StudySpace.build(["lqr"], spaces={"lqr": {"q_angle": FloatRange(5.0, 6.0)}})
    for (_, params), _ in _sample(space, 10):
        assert 5.0 <= params["q_angle"] <= 6.0


def test_hparams_have_the_same_keys_and_types_in_every_trial() -> None:
    space = StudySpace.build(["pid", "lqr"])
    seen = [space.hparams(agent, params) for (agent, params), _ in _sample(space)]
    keys = [list(h) for h in seen]
    assert all(k == keys[0] for k in keys)
    for h in seen:
        assert isinstance(h["agent"], str)
        assert all(isinstance(v, float) for k, v in h.items() if k != "agent")
        other = "pid" if h["agent"] == "lqr" else "lqr"
        assert all(math.isnan(v) for k, v in h.items() if k.startswith(other + "."))


def test_unknown_param_in_space_or_fixed_is_reported() -> None:
    with pytest.raises(UsageError, match=r"has no parameter 'nope'.*valid parameters"):
        StudySpace.build(["lqr"], fixed={"lqr": {"nope": 1}})
    with pytest.raises(UsageError, match="expects float"):
        StudySpace.build(["lqr"], fixed={"lqr": {"r": "big"}})


def test_parse_sweep_reports_the_key_and_what_is_allowed() -> None:
    with pytest.raises(UsageError, match="trails: unknown key; allowed: study, env, trials"):
        parse_sweep({"trails": 3, "agents": ["lqr"]}, where="s.yaml")
    with pytest.raises(UsageError, match=r"s.yaml: sampler: expected one of tpe, random, cmaes"):
        parse_sweep({"sampler": "grid"}, where="s.yaml")
    with pytest.raises(UsageError, match="trials: expected an integer >= 1"):
        parse_sweep({"trials": "ten"}, where="s.yaml")
    with pytest.raises(UsageError, match=r"agents.lqr.space.q_angle.*low < high"):
        parse_sweep({"agents": {"lqr": {"space": {"q_angle": {"float": [10, 1]}}}}}, "s.yaml")
    with pytest.raises(UsageError, match=r"agents.lqr.space.kp: lqr has no such parameter"):
        parse_sweep({"agents": {"lqr": {"space": {"kp": {"float": [1, 2]}}}}}, "s.yaml")
    with pytest.raises(UsageError, match=r"agents.lqr.colour: unknown key; allowed: space"):
        parse_sweep({"agents": {"lqr": {"colour": 1}}}, "s.yaml")
    with pytest.raises(UsageError, match=r"objectives.eval/mean: unknown metric; allowed"):
        parse_sweep({"objectives": {"eval/mean": "maximize"}}, "s.yaml")
    with pytest.raises(UsageError, match=r"agents.lqr.space.q_angle: 'float' bounds must be"):
        parse_sweep({"agents": {"lqr": {"space": {"q_angle": {"float": ["a", 2]}}}}}, "s.yaml")


def test_parse_objectives_forms() -> None:
    assert parse_objectives({"eval/mean_return": "max"}) == [("eval/mean_return", "maximize")]
    assert parse_objectives("train/timesteps") == [("train/timesteps", "minimize")]
    with pytest.raises(UsageError, match="maximize, minimize"):
        parse_objectives({"eval/mean_return": "up"})


def test_malformed_yaml_names_the_file_and_line(tmp_path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("agents: [lqr\ntrials: 3\n")
    with pytest.raises(UsageError, match=r"bad.yaml: malformed YAML \(line \d+, column \d+\)"):
        load_sweep_file(path)


def test_unknown_agent_in_yaml_suggests_names(tmp_path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("agents: [lqr, pdi]\n")
    with pytest.raises(UsageError, match=r"s.yaml: agents.pdi: unknown agent 'pdi' \(did you mean"):
        load_sweep_file(path)


def test_ready_sweep_files_are_valid() -> None:
    from pathlib import Path

    from cartpole_rl.agents import list_agents
    from cartpole_rl.tuning import SweepConfig

    known = {s.name for s in list_agents()}
    root = Path(__file__).resolve().parents[1] / "sweeps"
    paths = sorted(root.glob("*.yaml"))
    assert len(paths) >= 6  # quickstart, controllers, learners, frameworks, torchrl, robust
    for path in paths:
        config = SweepConfig.from_sources(path)
        assert config.agents and set(config.agents) <= known, path
        assert config.trials >= 1 and config.space().names == config.agents


def test_run_file_round_trip_and_validation(tmp_path) -> None:
    path = tmp_path / "best.yaml"
    spec = RunSpec(agent="pid", params={"kp": 20.0}, seed=5, eval=EvalSpec(seed=3))
    spec.to_yaml(path, {"trial": 1})
    assert RunSpec.from_yaml(path) == spec
    path.write_text("agent: pid\nparams: {kq: 1.0}\n")
    with pytest.raises(UsageError, match=r"best.yaml: params: pid has no parameter 'kq'"):
        RunSpec.from_yaml(path)
    path.write_text("agent: pid\nseed: -1\n")
    with pytest.raises(UsageError, match="seed: expected an integer >= 0"):
        RunSpec.from_yaml(path)
    path.write_text("agnt: pid\n")
    with pytest.raises(UsageError, match="agnt: unknown key"):
        RunSpec.from_yaml(path)


def test_a_run_files_evaluation_is_its_eval_block_only(tmp_path) -> None:
    path = tmp_path / "flat.yaml"
    path.write_text("agent: hill-climbing\nparams: {}\nseed: 7\neval_seed: 4\nepisodes: 50\n")
    refused = rf"^{re.escape(str(path))}: episodes: unknown key; allowed: .*eval"
    with pytest.raises(UsageError, match=refused):
        RunSpec.from_yaml(path)
    path.write_text("agent: hill-climbing\neval: {seed: 4, episodes: 50, every: 1000}\n")
    assert RunSpec.from_yaml(path).eval == EvalSpec(episodes=50, seed=4, every=1000)

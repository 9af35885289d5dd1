"""The trial objective: metrics as user attributes, reproducibility, pruning, TensorBoard."""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass

import numpy as np
import optuna
import pytest

from cartpole_rl.agents import get_spec, register_agent, unregister_agent
from cartpole_rl.agents.base import Learner
from cartpole_rl.agents.params import AgentParams, Interval, param
from cartpole_rl.runs import EvalSpec, RunSpec, execute
from cartpole_rl.spaces import FloatRange
from cartpole_rl.training import TrainingLog
from cartpole_rl.tuning import SweepConfig, open_storage, run_sweep
from cartpole_rl.tuning.writer import study_dirname

optuna.logging.set_verbosity(optuna.logging.WARNING)
METRIC_KEYS = (
    "eval/mean_return", "eval/std_return", "eval/solved", "train/timesteps",
    "train/episodes_to_solve", "train/episodes", "wall_time_s", "seed", "agent",
)  # fmt: skip
LEARNER = "q-learning"


@dataclass(frozen=True, kw_only=True)
class _ToyParams(AgentParams):
    skill: float = param(
        1.0, "return per episode", valid=Interval(0, 100), search=FloatRange(0.01, 10.0, log=True)
    )


class _ToyLearner(Learner):
    """Learns nothing: episode returns are ``skill * episode``; acts like bang-angle."""

    Params = _ToyParams

    def _predict_batch(self, obs, state, episode_start, deterministic):
        return (obs[:, 2] > 0).astype(np.int64), state

    def learn(self, env, budget=None, *, seed=None, callback=None, stop_when_solved=True):
        log = TrainingLog.for_env(env, callback, stop_when_solved=stop_when_solved)
        for episode in range(1, (budget or 100) + 1):
            value = min(500.0, self.params.skill * episode)
            if not log.record(value, int(value) or 1):
                break
        return log.result(wall_time_s=0.0)


@pytest.fixture
def toy_learner():
    register_agent("toy-learner", _ToyLearner, kind="learner", summary="test only")
    yield "toy-learner"
    unregister_agent("toy-learner")


def _trials(config: SweepConfig) -> list:
    storage = open_storage(config.storage)
    study = optuna.load_study(study_name=config.study_name, storage=storage)
    return study.get_trials(deepcopy=False)


def test_every_metric_is_a_user_attribute(tmp_path) -> None:
    config = SweepConfig(
        agents=["lqr"], trials=2, storage=str(tmp_path / "j.log"), tensorboard=None
    )
    run_sweep(config)
    for trial in _trials(config):
        attrs = trial.user_attrs
        for key in METRIC_KEYS:
            assert key in attrs, key
        assert trial.values == [attrs["eval/mean_return"]]


def test_trial_params_and_seed_reproduce_its_metrics(tmp_path, toy_learner) -> None:
    config = SweepConfig(
        agents=["pid", "lqr", LEARNER, toy_learner], trials=8, storage=str(tmp_path / "j.log"),
        tensorboard=None, sampler="random", pruner="none",
        budgets={LEARNER: 30, toy_learner: 150}, eval=EvalSpec(episodes=20, seed=3),
    )  # fmt: skip
    run_sweep(config)
    complete = [t for t in _trials(config) if t.state.name == "COMPLETE"]
    assert len(complete) == 8
    for trial in complete:
        attrs = trial.user_attrs
        spec = config.trial_spec(attrs["agent"], attrs["params"], attrs["seed"])
        assert spec.budget == config.budgets.get(attrs["agent"]) and spec.eval.seed == 3
        again = execute(spec).metrics()
        for key, value in again.items():
            if key != "wall_time_s":
                assert attrs[key] == value, (trial.number, key)


def test_trial_seeds_follow_the_sweep_seed_and_number(tmp_path) -> None:
    from cartpole_rl.tuning import trial_seed

    config = SweepConfig(agents=["pid"], trials=3, seed=11, storage=str(tmp_path / "j.log"),
                         tensorboard=None)  # fmt: skip
    run_sweep(config)
    assert [t.user_attrs["seed"] for t in _trials(config)] == [trial_seed(11, n) for n in range(3)]


def test_pruner_sees_the_rolling_training_mean(tmp_path, toy_learner) -> None:
    config = SweepConfig(
        agents=[toy_learner], trials=12, storage=str(tmp_path / "j.log"), tensorboard=None,
        sampler="random", pruner="median", report_every=5, budgets={toy_learner: 100},
    )  # fmt: skip
    result = run_sweep(config)
    trials = _trials(config)
    assert result.n_complete == 12
    assert all(t.intermediate_values for t in trials)
    first = trials[0]
    assert sorted(first.intermediate_values)[:2] == [5, 10]
    assert first.intermediate_values[5] == pytest.approx(
        np.mean([first.params["skill"] * i for i in range(1, 6)])
    )
    pruned = [t for t in trials if t.state.name == "PRUNED"]
    assert pruned and result.n_pruned == len(pruned)  # weak skills were cut short
    for trial in pruned:  # stopped early, never evaluated
        assert "eval/mean_return" not in trial.user_attrs
        assert trial.user_attrs["train/episodes"] < 100


def test_multi_objective_gives_a_pareto_front(tmp_path, toy_learner) -> None:
    config = SweepConfig(
        agents=["lqr", toy_learner], trials=8, storage=str(tmp_path / "j.log"), tensorboard=None,
        sampler="random", budgets={toy_learner: 50},
        objectives=[("eval/mean_return", "maximize"), ("train/timesteps", "minimize")],
    )  # fmt: skip
    result = run_sweep(config)
    assert result.n_complete == 8 and result.n_pruned == 0
    assert result.best and all(len(b["values"]) == 2 for b in result.best)
    assert any(b["agent"] == "lqr" and b["values"][1] == 0 for b in result.best)


def _hparams_by_run(root) -> dict[str, dict]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from tensorboard.plugins.hparams import metadata

    out = {}
    for run in sorted(p for p in root.iterdir() if p.name.startswith("trial-")):
        acc = EventAccumulator(str(run), size_guidance={"tensors": 0})
        acc.Reload()
        content = acc.PluginTagToContent("hparams")
        start = metadata.parse_session_start_info_plugin_data(
            content[metadata.SESSION_START_INFO_TAG]
        )
        end = metadata.parse_session_end_info_plugin_data(content[metadata.SESSION_END_INFO_TAG])
        values = {}
        for key, value in start.hparams.items():
            kind = value.WhichOneof("kind")
            values[key] = (kind, getattr(value, kind))
        scalars = {tag: acc.Scalars(tag)[-1].value for tag in acc.Tags()["scalars"]}
        experiment = metadata.parse_experiment_plugin_data(content[metadata.EXPERIMENT_TAG])
        out[run.name] = {"hparams": values, "status": end.status, "scalars": scalars,
                         "experiment": experiment}  # fmt: skip
    return out


def _joint_tensorboard_check(tmp_path, learner: str) -> None:
    config = SweepConfig(
        agents=["pid", "lqr", learner], trials=9, storage=str(tmp_path / "j.log"),
        tensorboard=str(tmp_path / "runs"), sampler="random", budgets={learner: 40},
        study="joint/../study", eval=EvalSpec(episodes=20),
    )  # fmt: skip
    result = run_sweep(config)
    trials = _trials(config)
    complete = [t for t in trials if t.state.name == "COMPLETE"]
    assert len(complete) == 9
    counts = {a: sum(t.user_attrs["agent"] == a for t in complete) for a in config.agents}
    assert sum(counts.values()) == 9 == sum(result.per_agent.values())
    assert {a: n for a, n in counts.items() if n} == result.per_agent
    root = tmp_path / "runs" / study_dirname(config.study_name)
    runs = _hparams_by_run(root)
    assert set(runs) == {f"trial-{t.number:04d}" for t in trials}
    keys = {tuple(sorted(r["hparams"])) for r in runs.values()}
    assert len(keys) == 1  # the same keys in every trial
    types = {k: {r["hparams"][k][0] for r in runs.values()} for k in next(iter(keys))}
    assert all(len(kinds) == 1 for kinds in types.values())  # and the same value types
    assert types["agent"] == {"string_value"}
    experiment = next(iter(runs.values()))["experiment"]  # TensorBoard reads one of them
    infos = {info.name: info for info in experiment.hparam_infos}
    assert set(infos) == set(next(iter(keys)))
    agents = [v.string_value for v in infos["agent"].domain_discrete.values]
    assert agents == sorted(config.agents)  # as TensorBoard's own builder writes a domain
    assert {m.name.tag for m in experiment.metric_infos} >= {"eval/mean_return", "trial/state"}
    for trial in trials:
        run = runs[f"trial-{trial.number:04d}"]
        agent = trial.user_attrs["agent"]
        assert run["hparams"]["agent"][1] == agent
        for name, value in trial.params.items():
            if name != "agent":
                assert run["hparams"][name][1] == pytest.approx(value)
        others = [k for k in run["hparams"] if k != "agent" and not k.startswith(agent + ".")]
        for key in others:  # not applicable: a placeholder of the same type
            kind, value = run["hparams"][key]
            assert math.isnan(value) if kind == "number_value" else value in ("", False)
        state = {"COMPLETE": 0, "PRUNED": 1, "FAIL": 2}[trial.state.name]
        assert run["scalars"]["trial/state"] == state
        assert run["status"] == (1 if state == 0 else 2)  # STATUS_SUCCESS / STATUS_FAILURE
        if state == 0:
            assert run["scalars"]["eval/mean_return"] == pytest.approx(
                trial.user_attrs["eval/mean_return"]
            )
    study_run = root / "study"
    from cartpole_rl.tensorboard import read_scalars

    best = read_scalars(study_run)["study/best/eval/mean_return"]
    assert [s for s, _ in best] == sorted(t.number for t in complete)
    assert all(b2 >= b1 for (_, b1), (_, b2) in itertools.pairwise(best))


def test_joint_pid_lqr_q_learning_hparams_in_tensorboard(tmp_path) -> None:
    _joint_tensorboard_check(tmp_path, "q-learning")


def test_joint_study_with_another_learner_hparams_in_tensorboard(tmp_path) -> None:
    _joint_tensorboard_check(tmp_path, "hill-climbing")


def test_a_controller_run_reports_no_training() -> None:
    metrics = execute(RunSpec(agent="pid", eval=EvalSpec(episodes=10))).metrics()
    assert metrics["train/timesteps"] == 0 and metrics["train/episodes"] == 0
    assert metrics["eval/mean_return"] == 500.0
    assert get_spec("pid").kind == "controller"


def test_surplus_trials_are_refused_and_dead_workers_trials_failed(tmp_path) -> None:
    import socket

    from cartpole_rl.tuning.objective import SurplusTrial
    from cartpole_rl.tuning.runner import _counts, _gate

    config = SweepConfig(agents=["lqr"], trials=2, storage=str(tmp_path / "j.log"),
                         tensorboard=None, eval=EvalSpec(episodes=5))  # fmt: skip
    run_sweep(config)
    study = optuna.load_study(study_name="lqr", storage=open_storage(config.storage))
    extra = study.ask()
    with pytest.raises(SurplusTrial):  # two trials ahead of it are complete already
        _gate(study, 2, socket.gethostname())(extra)
    assert extra.user_attrs["skipped"].startswith("surplus")
    study.tell(extra, state=optuna.trial.TrialState.FAIL)
    # a RUNNING trial of a worker that died (SIGKILL) on this host is failed, then retried
    orphan = study.ask()
    orphan.set_user_attr("worker", f"{socket.gethostname()}:{2**22 + 12345}")
    assert _counts(study, socket.gethostname()) == (2, 0)
    assert study.trials[orphan.number].state.name == "FAIL"
    config = dataclasses.replace(config, trials=3)
    assert run_sweep(config).n_complete == 3


def test_a_swing_up_study_shows_the_time_to_upright_in_tensorboard(tmp_path) -> None:
    config = SweepConfig(
        agents=["energy-swingup"], trials=2, storage=str(tmp_path / "j.log"),
        tensorboard=str(tmp_path / "runs"), sampler="random", env="cartpole_rl/CartPoleSwingUp-v0",
        eval=EvalSpec(episodes=4),
    )  # fmt: skip
    run_sweep(config)
    runs = _hparams_by_run(tmp_path / "runs" / study_dirname(config.study_name))
    trials = _trials(config)
    assert any(t.user_attrs["eval/time_to_upright"] is not None for t in trials)
    for trial in trials:
        run = runs[f"trial-{trial.number:04d}"]
        tags = {m.name.tag for m in run["experiment"].metric_infos}
        assert "eval/time_to_upright" in tags
        value = trial.user_attrs["eval/time_to_upright"]
        if value is None:  # never up: no scalar (a metric without a value)
            assert "eval/time_to_upright" not in run["scalars"]
        else:
            assert run["scalars"]["eval/time_to_upright"] == value


def test_the_study_names_its_metrics_and_pads_its_run_names(tmp_path) -> None:
    from cartpole_rl.tuning.writer import RUN_WIDTH_ATTR, run_width

    config = SweepConfig(
        agents=["lqr"], trials=2, storage=str(tmp_path / "j.log"),
        tensorboard=str(tmp_path / "runs"), eval=EvalSpec(episodes=5),
        objectives=[("eval/mean_return", "maximize"), ("train/timesteps", "minimize")],
    )  # fmt: skip
    run_sweep(config)
    study = optuna.load_study(study_name="lqr", storage=open_storage(config.storage))
    assert study.metric_names == ["eval/mean_return", "train/timesteps"]
    assert study.user_attrs[RUN_WIDTH_ATTR] == 4 == run_width(2) < run_width(123_456) == 6
    assert sorted(p.name for p in (tmp_path / "runs" / "lqr").iterdir()) == [
        "study", "trial-0000", "trial-0001",
    ]  # fmt: skip
    config = dataclasses.replace(config, trials=3)  # resumed: names kept as they were
    run_sweep(config)
    assert (tmp_path / "runs" / "lqr" / "trial-0002").is_dir()


@pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")
def test_a_study_made_elsewhere_keeps_its_metric_names_and_pads_its_run_names(tmp_path) -> None:
    storage = open_storage(str(tmp_path / "j.log"))
    old = optuna.create_study(study_name="lqr", storage=storage, direction="maximize")
    old.set_user_attr("cartpole_rl", {"agents": ["lqr"]})  # no recorded run-name width
    old.set_metric_names(["my/name"])
    config = SweepConfig(agents=["lqr"], trials=2, storage=str(tmp_path / "j.log"),
                         tensorboard=str(tmp_path / "runs"), eval=EvalSpec(episodes=5))  # fmt: skip
    run_sweep(config)
    study = optuna.load_study(study_name="lqr", storage=storage)
    assert study.metric_names == ["my/name"]  # never overwritten
    runs = sorted(p.name for p in (tmp_path / "runs" / "lqr").iterdir())
    assert runs == ["study", "trial-0000", "trial-0001"]

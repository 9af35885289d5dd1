"""Sweeps with a robust evaluation: ``robust:`` / ``--robust``, ``eval.perturbation``."""

from __future__ import annotations

import json
from pathlib import Path

import optuna
import pytest

from cartpole_rl.cli import main
from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import Perturbation
from cartpole_rl.runs import EvalSpec, RunSpec, execute
from cartpole_rl.tuning import SweepConfig, open_storage, run_sweep

ROBUST_KEYS = ("robust/mean_return", "robust/std_return", "robust/min_return", "robust/solved")
JOINT = """\
trials: 6
sampler: random
seed: 3
eval: {episodes: 20, seed: 1}
robust: {perturb: realworld-medium, episodes: 20, seed: 5}
objectives: {eval/mean_return: maximize, robust/mean_return: maximize}
agents:
  lqr: {}
  pid: {}
  bang-angle-velocity: {}
  q-learning: {budget: 30}
"""


def _study(config: SweepConfig) -> optuna.Study:
    return optuna.load_study(study_name=config.study_name, storage=open_storage(config.storage))


@pytest.fixture(scope="module")
def joint(tmp_path_factory) -> tuple[SweepConfig, optuna.Study]:
    """One joint sweep, eval vs robust: its config and study (TensorBoard under ``runs``)."""
    root = tmp_path_factory.mktemp("joint")
    path = root / "joint.yaml"
    path.write_text(JOINT)
    flags = {"storage": str(root / "j.log"), "tensorboard": str(root / "runs")}
    config = SweepConfig.from_sources(path, flags)
    run_sweep(config)
    return config, _study(config)


def _complete(study: optuna.Study) -> list:
    return [t for t in study.get_trials() if t.state.name == "COMPLETE"]


def test_every_trial_records_the_robust_metrics_of_its_run_spec(joint) -> None:
    config, study = joint
    assert config.robust == EvalSpec(perturbation="realworld-medium", episodes=20, seed=5)
    trials = _complete(study)
    assert len(trials) == 6
    for trial in trials:
        attrs = trial.user_attrs
        spec = config.trial_spec(attrs["agent"], attrs["params"], attrs["seed"])
        assert spec.robust == config.robust
        metrics = execute(spec).metrics()
        assert {k: attrs[k] for k in ROBUST_KEYS} == {k: metrics[k] for k in ROBUST_KEYS}
        assert attrs["eval/mean_return"] == metrics["eval/mean_return"]
    # the perturbation bites: some trial does worse perturbed than nominal
    assert any(
        t.user_attrs["robust/mean_return"] < t.user_attrs["eval/mean_return"] for t in trials
    )


def test_a_pareto_front_of_eval_against_robust_return(joint) -> None:
    _, study = joint
    trials = _complete(study)
    front = study.best_trials
    assert front

    def dominates(a, b) -> bool:
        return all(x >= y for x, y in zip(a.values, b.values, strict=True)) and a.values != b.values

    for trial in trials:
        assert trial.values == [
            trial.user_attrs["eval/mean_return"], trial.user_attrs["robust/mean_return"]
        ]  # fmt: skip
        on_front = trial.number in {t.number for t in front}
        assert on_front == (not any(dominates(other, trial) for other in trials))


def _experiment_metrics(run: Path) -> set[str]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from tensorboard.plugins.hparams import metadata

    acc = EventAccumulator(str(run))
    acc.Reload()
    content = acc.PluginTagToContent("hparams")[metadata.EXPERIMENT_TAG]
    experiment = metadata.parse_experiment_plugin_data(content)
    return {m.name.tag for m in experiment.metric_infos}


def test_hparams_metrics_include_the_robust_ones_in_every_trial(joint, tmp_path) -> None:
    config, study = joint
    root = Path(config.tensorboard) / config.study_name
    runs = sorted(root.glob("trial-*"))
    assert len(runs) == len(study.trials)
    shown = [_experiment_metrics(run) for run in runs]
    assert all(metrics == shown[0] for metrics in shown)  # the same list in every trial
    assert set(ROBUST_KEYS) | {"eval/mean_return", "trial/state"} <= shown[0]
    from cartpole_rl.tensorboard import read_scalars

    trial = _complete(study)[0]
    scalars = read_scalars(root / f"trial-{trial.number:04d}")
    assert scalars["robust/mean_return"][-1][1] == pytest.approx(
        trial.user_attrs["robust/mean_return"]
    )
    plain = SweepConfig(
        agents=["lqr"], trials=1, storage=str(tmp_path / "j.log"), tensorboard=str(tmp_path)
    )
    run_sweep(plain)  # without a robust evaluation, no robust metrics
    assert not set(ROBUST_KEYS) & _experiment_metrics(tmp_path / "lqr" / "trial-0000")


def test_robust_objective_from_the_flags_and_export_best_round_trips(tmp_path, capsys) -> None:
    best = tmp_path / "best.yaml"
    argv = [
        "sweep", "--agent", "lqr", "--agent", "pid", "--trials", "4", "--sampler", "random",
        "--episodes", "10", "--perturb", "packer-random", "--robust", "realworld-medium",
        "--robust-episodes", "15", "--objective", "robust/mean_return",
        "--storage", str(tmp_path / "j.log"), "--tensorboard", "none",
        "--export-best", str(best),
    ]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "robust/mean_return maximize" in out
    assert "robust/mean_return" in out.splitlines()[2]  # the table's header
    config = SweepConfig(agents=["lqr", "pid"], storage=str(tmp_path / "j.log"))
    study = _study(config)
    trials = _complete(study)
    assert study.best_value == max(t.user_attrs["robust/mean_return"] for t in trials)
    assert all(t.values == [t.user_attrs["robust/mean_return"]] for t in trials)
    attrs = study.user_attrs["cartpole_rl"]
    assert attrs["eval"]["perturbation"]["name"] == "packer-random"
    assert attrs["robust"]["perturbation"]["name"] == "realworld-medium"
    assert attrs["robust"]["episodes"] == 15
    spec = RunSpec.from_yaml(best)
    assert spec.robust == EvalSpec(perturbation="realworld-medium", episodes=15)
    assert spec.eval == EvalSpec(perturbation="packer-random", episodes=10)
    metrics = execute(spec).metrics()
    assert metrics["robust/mean_return"] == study.best_value
    assert RunSpec.from_dict(spec.to_dict()) == spec
    assert main(["evaluate", "--config", str(best), "--json"]) == 0  # loads and runs
    evaluated = json.loads(capsys.readouterr().out)
    assert evaluated["mean_return"] == metrics["eval/mean_return"]


def test_the_summary_shows_robust_return_only_with_a_robust_evaluation(tmp_path, capsys) -> None:
    common = ["--trials", "1", "--episodes", "5", "--tensorboard", "none"]
    assert main(["sweep", "--agent", "lqr", "--storage", str(tmp_path / "a.log"), *common]) == 0
    assert "robust/mean_return" not in capsys.readouterr().out
    argv = ["sweep", "--agent", "lqr", "--storage", str(tmp_path / "b.log"), "--robust", "nominal"]
    assert main([*argv, *common]) == 0
    header = capsys.readouterr().out.splitlines()[2].split()
    assert header[:5] == ["trial", "agent", "eval/mean_return", "robust/mean_return",
                          "train/timesteps"]  # fmt: skip


BAD = [
    ("eval: {perturbation: realworld-mediun}", "eval.perturbation: unknown perturbation preset "
     "'realworld-mediun' (did you mean 'realworld-medium'?)"),
    ("robust: {perturb: packer-randm}", "robust.perturbation: unknown perturbation preset "
     "'packer-randm' (did you mean 'packer-random'?)"),
    ("robust: {episodes: 10}", "robust: the second evaluation needs a perturbation"),
    ("robust: {perturbation: nominal, episodes: 0}", "robust.episodes: expected an integer >= 1"),
    ("robust: {perturbation: nominal, every: 100}", "robust.every: unknown key"),
    ("eval: {perturb: nominal, perturbation: nominal}", "eval.perturbation: given twice"),
    ("env: MountainCar-v0\nrobust: {perturbation: nominal}",
     "robust.perturbation: perturbations act on CartPole, but 'MountainCar-v0' is not one"),
    ("env: MountainCar-v0\neval: {perturb: nominal}",
     "eval.perturbation: perturbations act on CartPole"),
    ("objectives: {robust/mean_return: max}", "objectives: robust/mean_return needs the robust"),
]  # fmt: skip


@pytest.mark.parametrize(("text", "message"), BAD, ids=[b[1].split(":")[0] for b in BAD])
def test_bad_sweep_files_exit_2_naming_file_and_key(tmp_path, capsys, text, message) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(f"{text}\nagents: [random]\n")
    assert main(["sweep", str(path), "--storage", str(tmp_path / "j.log")]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {message}" in err and err.count("\n") == 1, err
    assert not (tmp_path / "j.log").exists()  # refused before the storage is touched


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--perturb", "packer-randm"], "--perturb: unknown perturbation preset 'packer-randm'"),
        (["--robust", "hard"], "--robust: unknown perturbation preset 'hard'"),
        (["--robust-episodes", "5"], "robust: the second evaluation needs a perturbation"),
    ],
)
def test_bad_flags_exit_2(tmp_path, capsys, flags, message) -> None:
    argv = ["sweep", "--agent", "lqr", "--storage", str(tmp_path / "j.log"), *flags]
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_flags_override_the_files_robust_evaluation_field_by_field(tmp_path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("robust: {perturbation: packer-random, episodes: 50, seed: 2}\nagents: [lqr]\n")
    flags = {"robust_perturbation": "realworld-easy", "robust_episodes": 7}
    config = SweepConfig.from_sources(path, flags)
    assert config.robust == EvalSpec(perturbation="realworld-easy", episodes=7, seed=2)
    assert SweepConfig.from_sources(path).robust == EvalSpec(perturbation="packer-random",
                                                             episodes=50, seed=2)  # fmt: skip


def test_sweep_config_robust_validation() -> None:
    config = SweepConfig(agents=["lqr"], robust={"perturbation": "realworld-medium"})
    assert config.robust == EvalSpec(perturbation=Perturbation.preset("realworld-medium"))
    assert config.trial_spec("lqr", {}, seed=1).robust == config.robust
    assert config.study_attrs()["robust"] == config.robust.to_dict()
    assert config.study_attrs()["eval"]["perturbation"] is None
    assert SweepConfig(agents=["lqr"]).trial_spec("lqr", {}, seed=1).robust is None
    bad = [
        ({"episodes": 5}, r"^robust: the second evaluation needs a perturbation"),
        (EvalSpec(episodes=5), r"^robust: the second evaluation needs a perturbation"),
        (EvalSpec(perturbation="nominal", every=10), r"^robust: .* takes no every/stop"),
        ({"perturbation": "realworld"}, r"^robust.perturbation: unknown perturbation preset"),
        ({"perturbation": "nominal", "seed": -1}, r"^robust.seed: expected an integer >= 0"),
        ({"perturbation": "nominal", "often": 1}, r"^robust: expected a mapping with keys"),
    ]
    for robust, message in bad:
        with pytest.raises(UsageError, match=message):
            SweepConfig(agents=["lqr"], robust=robust)
    with pytest.raises(
        UsageError, match=r"^robust.perturbation: perturbations act on CartPole"
    ) as caught:
        SweepConfig(agents=["random"], env="MountainCar-v0", robust={"perturbation": "nominal"})
    assert caught.value.key == "robust.perturbation"
    with pytest.raises(UsageError, match=r"^objectives: robust/min_return needs the robust"):
        SweepConfig(agents=["lqr"], objectives=[("robust/min_return", "maximize")])


def test_the_best_value_of_each_agent_is_reported_best_first(tmp_path, capsys) -> None:
    from cartpole_rl.cli.sweep_cmd import print_summary

    config = SweepConfig(
        agents=["lqr", "pid", "bang-angle-velocity"], trials=8, sampler="random",
        storage=str(tmp_path / "j.log"), tensorboard=None, eval=EvalSpec(episodes=5),
        robust=EvalSpec(perturbation="realworld-medium", episodes=10),
        objectives=[("robust/mean_return", "maximize")],
    )  # fmt: skip
    result = run_sweep(config)
    best: dict[str, float] = {}
    for trial in _complete(_study(config)):
        agent = trial.user_attrs["agent"]
        best[agent] = max(best.get(agent, -1.0), trial.user_attrs["robust/mean_return"])
    assert len(best) > 1
    assert result.best_per_agent == dict(sorted(best.items(), key=lambda item: -item[1]))
    print_summary(result.to_dict())
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("best robust"))
    assert line.split(": ")[1].split(", ")[0] == f"{next(iter(result.best_per_agent))} " + (
        f"{next(iter(result.best_per_agent.values())):.4g}"
    )

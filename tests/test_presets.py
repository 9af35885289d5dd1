"""Agent presets: the registry, runs, the CLI (train, evaluate, sweep, list) and plans."""

import json
from pathlib import Path

import pytest

from cartpole_rl.agents import Preset, get_spec, list_agents, make_agent, register_preset
from cartpole_rl.agents.presets import ZOO_OVER_DEFAULTS
from cartpole_rl.agents.registry import unregister_preset
from cartpole_rl.benchmark.plan import Plan
from cartpole_rl.cli import main
from cartpole_rl.errors import UnknownPresetError, UsageError
from cartpole_rl.runs import RunSpec, execute
from cartpole_rl.tuning.config import SweepConfig

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def stiff():
    """A preset of lqr and of hill-climbing for the duration of a test."""
    presets = {
        "lqr": Preset("stiff", {"q_angle": 500.0, "r": 2.0}, "a stiffer pole", "a test"),
        "hill-climbing": Preset("stiff", {"noise": 0.9}, "bigger steps", "a test"),
    }
    for agent, preset in presets.items():
        register_preset(agent, preset)
    yield presets
    for agent in presets:
        unregister_preset(agent, "stiff")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_a_preset_sets_its_params_over_the_defaults_and_explicit_params_win(stiff):
    defaults = get_spec("lqr").defaults
    agent = make_agent("lqr", preset="stiff")
    assert agent.params.to_dict() == {**defaults, "q_angle": 500.0, "r": 2.0}
    assert make_agent("lqr", preset="stiff", r=3.0).params.to_dict() == {
        **agent.params.to_dict(),
        "r": 3.0,
    }
    reference = make_agent("lqr", q_angle=500.0, r=2.0)
    assert agent.gain.tolist() == reference.gain.tolist()


def test_an_unknown_preset_suggests_the_nearest_and_lists_the_agents_presets(stiff):
    with pytest.raises(UnknownPresetError, match=r"\(did you mean 'stiff'\?\); its presets: stiff"):
        make_agent("lqr", preset="stif")
    with pytest.raises(UnknownPresetError, match="pid has no preset 'stiff'; its presets: none"):
        make_agent("pid", preset="stiff")


def test_a_preset_with_params_the_agent_does_not_have_is_refused():
    with pytest.raises(UsageError, match="lqr has no parameter 'lr'"):
        register_preset("lqr", Preset("bad", {"lr": 1.0}, "no such param", "a test"))
    assert "bad" not in get_spec("lqr").presets


def test_every_framework_agent_has_the_zoo_preset_which_is_its_defaults():
    frameworks = [s for s in list_agents("framework") if s.name != "sb3-a2c"] + [
        get_spec("sb3-a2c")
    ]
    for spec in frameworks:
        zoo = spec.preset("zoo")
        over = ZOO_OVER_DEFAULTS.get(spec.name, {})
        assert spec.validate({}, "zoo") == {**spec.defaults, **over}, spec.name
        assert zoo.source.startswith("rl-zoo3 hyperparams/"), spec.name
    assert set(ZOO_OVER_DEFAULTS) == {"torchrl-dqn"}


def test_torchrl_dqn_zoo_is_its_defaults_before_issue_13():
    """The params it ran with until its defaults went on (the README's zoo figures)."""
    spec = get_spec("torchrl-dqn")
    zoo = spec.validate({}, "zoo")
    assert (zoo["buffer_size"], zoo["eps_end"], zoo["n_steps"]) == (100_000, 0.02, 1)
    ours = spec.defaults
    assert (ours["buffer_size"], ours["eps_end"], ours["n_steps"]) == (1_000_000, 0.0, 3)


def test_every_builtin_preset_validates_and_says_where_it_came_from():
    for spec in list_agents():
        for name, preset in spec.presets.items():
            assert preset.name == name and preset.summary and preset.source
            spec.validate({}, name)
            if preset.source.startswith("sweeps/"):  # found by one of our sweeps
                assert (REPO / preset.source).is_file(), preset.source
                assert preset.study_seed is not None and preset.trial is not None
                assert preset.measured, f"{spec.name} {name}: no measured figure"


def test_a_run_with_a_preset_builds_it_and_reads_back_from_its_file(stiff, tmp_path):
    spec = RunSpec(agent="lqr", preset="stiff", params={"r": 3.0})
    agent = spec.build()
    assert agent.params.q_angle == 500.0 and agent.params.r == 3.0
    assert spec.to_dict()["preset"] == "stiff"
    spec.to_yaml(tmp_path / "run.yaml")
    assert RunSpec.from_yaml(tmp_path / "run.yaml") == spec
    assert "preset" not in RunSpec(agent="lqr").to_dict()


def test_a_run_with_an_unknown_preset_or_a_preset_of_a_loaded_agent_is_refused(stiff, tmp_path):
    with pytest.raises(UsageError, match=r"preset: lqr has no preset 'stif' \(did you mean"):
        RunSpec(agent="lqr", preset="stif")
    with pytest.raises(UsageError, match=r"run\.yaml: preset: lqr has no preset"):
        RunSpec.from_dict({"agent": "lqr", "preset": "soft"}, where="run.yaml")
    saved = tmp_path / "agent.npz"
    with pytest.raises(UsageError, match="--preset cannot change a loaded agent"):
        RunSpec(agent="hill-climbing", preset="stiff", load=str(saved))


def test_evaluate_preset_equals_the_same_params_given_with_set(stiff, capsys):
    code, out, _ = run(capsys, "evaluate", "lqr", "--preset", "stiff", "--episodes", "5", "--json")
    by_preset = json.loads(out)
    code2, out2, _ = run(
        capsys, "evaluate", "lqr", "--set", "q_angle=500", "--set", "r=2", "--episodes", "5",
        "--json",
    )  # fmt: skip
    by_set = json.loads(out2)
    assert code == code2 == 0
    assert by_preset["params"] == by_set["params"]
    assert by_preset["episode_returns"] == by_set["episode_returns"]


def test_set_wins_over_the_preset_and_says_so(stiff, capsys):
    code, out, err = run(
        capsys, "evaluate", "lqr", "--preset", "stiff", "--set", "r=0.5", "--episodes", "2",
        "--json",
    )  # fmt: skip
    assert code == 0
    assert json.loads(out)["params"]["r"] == 0.5 and json.loads(out)["params"]["q_angle"] == 500.0
    assert "r=0.5 from --set/--params wins over the 'stiff' preset's r=2.0" in err


def test_train_with_a_preset_trains_with_its_params(stiff, capsys):
    code, out, _ = run(
        capsys, "train", "hill-climbing", "--preset", "stiff", "--episodes", "3", "--json"
    )
    assert code == 0 and json.loads(out)["params"]["noise"] == 0.9


def test_cli_bad_presets_exit_2_with_the_agents_presets(stiff, capsys):
    code, _, err = run(capsys, "train", "hill-climbing", "--preset", "stif", "--episodes", "3")
    assert code == 2 and "(did you mean 'stiff'?); its presets: stiff" in err
    code, _, err = run(capsys, "evaluate", "--all", "--preset", "stiff")
    assert code == 2 and "--preset" in err
    code, _, err = run(capsys, "sweep", "--agent", "pid", "--preset", "stiff", "--trials", "1")
    assert code == 2 and "--preset: pid has no preset 'stiff'" in err


def test_list_json_shows_each_agents_presets_with_where_they_came_from(stiff, capsys):
    code, out, _ = run(capsys, "list", "--json")
    agents = {a["name"]: a for a in json.loads(out)["agents"]}
    assert code == 0
    assert agents["lqr"]["presets"]["stiff"] == {
        "params": {"q_angle": 500.0, "r": 2.0}, "summary": "a stiffer pole", "source": "a test",
        "study_seed": None, "trial": None, "measured": "",
    }  # fmt: skip
    assert agents["pid"]["presets"] == {}
    assert "zoo" in agents["sb3-ppo"]["presets"]


def test_a_sweep_preset_fixes_its_params_unless_the_sweep_searches_or_fixes_them(stiff):
    config = SweepConfig.from_sources(None, {"preset": "stiff"}, ["lqr"])
    part = config.space().part("lqr")
    assert part.fixed == {"q_angle": 500.0, "r": 2.0}
    assert "q_angle" not in part.space and "r" not in part.space and "q_x" in part.space
    config = SweepConfig(
        agents=["lqr"], presets={"lqr": "stiff"}, fixed={"lqr": {"r": 1.0}},
        spaces={"lqr": {"q_angle": get_spec("lqr").space["q_angle"]}},
    )  # fmt: skip
    part = config.space().part("lqr")
    assert part.fixed == {"r": 1.0} and "q_angle" in part.space
    assert config.study_attrs()["presets"] == {"lqr": "stiff"}


def test_a_sweep_file_preset_and_a_trial_of_it(stiff, tmp_path, capsys):
    sweep = tmp_path / "stiff.yaml"
    sweep.write_text("trials: 2\ntensorboard: none\nagents:\n  lqr: {preset: stiff}\n")
    journal = tmp_path / "journal.log"
    code, _, _ = run(capsys, "sweep", str(sweep), "--storage", str(journal), "--json")
    assert code == 0
    import optuna

    from cartpole_rl.tuning.storage import open_storage

    study = optuna.load_study(study_name="stiff", storage=open_storage(str(journal)))
    for trial in study.trials:
        assert "q_angle" not in trial.params and "r" not in trial.params
        spec = RunSpec(agent="lqr", params={**trial.params, "q_angle": 500.0, "r": 2.0},
                       seed=trial.user_attrs["seed"])  # fmt: skip
        assert execute(spec).metrics()["eval/mean_return"] == trial.values[0]
    sweep.write_text("trials: 2\nagents:\n  lqr: {preset: [stiff]}\n")
    code, _, err = run(capsys, "sweep", str(sweep), "--storage", str(journal))
    assert code == 2 and "agents.lqr.preset: expected a preset name" in err


def test_a_plan_entry_with_a_preset(stiff):
    plan = Plan.from_dict(
        {"agents": [{"agent": "lqr", "preset": "stiff"}], "envs": ["CartPole-v1"], "seeds": 1}
    )
    (only,) = plan.runs()
    assert only.spec.preset == "stiff" and only.spec.build().params.q_angle == 500.0
    with pytest.raises(UsageError, match="agents: lqr: preset: lqr has no preset 'soft'"):
        Plan.from_dict(
            {"agents": [{"agent": "lqr", "preset": "soft"}], "envs": ["CartPole-v1"], "seeds": 1}
        ).runs()

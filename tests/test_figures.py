"""Figures that tell the truth (issue 32, part 4): what each panel plots is what its labels
say, the score line stays within the scores, counts are counted on whole-number axes, and every
file written is named."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

import cartpole_rl.benchmark.figures as benchmark_figures
import cartpole_rl.plots as plots
from cartpole_rl.benchmark.stats import rolling_mean
from cartpole_rl.solved import SolvedCriterion
from cartpole_rl.training import TrainingLog


@pytest.fixture
def axes():
    plt = plots._pyplot()
    fig, ax = plt.subplots()
    yield ax
    plt.close(fig)


@pytest.fixture
def drawn(monkeypatch):
    """The figures the plot functions save (kept open for inspection, nothing written)."""
    plt = plots._pyplot()
    figures = []
    close = plt.close
    monkeypatch.setattr(plots, "_save", lambda fig, path: figures.append(fig))
    monkeypatch.setattr(benchmark_figures, "_save", plots._save)  # imported by name there
    monkeypatch.setattr(plt, "close", lambda fig: None)
    yield figures
    for fig in figures:
        close(fig)


def lines(ax) -> dict[str, np.ndarray]:
    return {line.get_label(): np.asarray(line.get_ydata(), float) for line in ax.get_lines()}


def whole(ticks) -> bool:
    return all(float(t).is_integer() for t in ticks)


def test_the_score_line_is_the_solved_rules_mean_and_never_passes_the_best_score(axes):
    # sysid-lqr on v1: one short exploring episode, then 500 each time. The old degree-4 trend
    # went from 400 up to ~515 on these.
    scores = np.array([30.0] + [500.0] * 149)
    plots.score_axes(axes, scores, "t", threshold=475.0)
    drawn_lines = lines(axes)
    full = drawn_lines["mean of the last 100 episodes"]
    partial = drawn_lines["mean of the last 100 episodes (fewer so far)"]
    assert np.array_equal(np.concatenate([partial, full[1:]]), rolling_mean(scores, 100))
    assert len(partial) == 100 and len(full) == 51  # dashed until the window is full
    assert max(full.max(), partial.max()) <= scores.max() == 500.0
    assert np.array_equal(drawn_lines["threshold 475"], [475.0, 475.0])
    # where the full line first reaches the threshold is where the rule says solved
    criterion = SolvedCriterion(475.0)
    criterion.extend(scores)
    first = int(np.argmax(full >= 475.0)) + 100  # episode number of that point
    assert first - 100 == criterion.episodes_to_solve
    assert whole(axes.get_xticks()) and axes.get_ylabel() == "Score (episode return)"


@pytest.mark.parametrize("seed", range(5))
def test_the_score_line_stays_within_the_scores(axes, seed):
    scores = np.random.default_rng(seed).integers(8, 201, size=int(30 + 40 * seed)).astype(float)
    plots.score_axes(axes, scores, "t")
    for values in lines(axes).values():
        assert scores.min() <= values.min() and values.max() <= scores.max()


def test_an_evaluation_draws_its_mean_not_a_trend(axes):
    scores = np.array([10.0, 30.0, 20.0, 60.0])
    plots.score_axes(axes, scores, "t", threshold=195.0, window=None)
    assert set(lines(axes)) == {"mean 30.00 over 4 episodes", "threshold 195"}
    assert lines(axes)["mean 30.00 over 4 episodes"].tolist() == [30.0, 30.0]


def test_the_length_histogram_counts_episodes_on_a_whole_number_axis(axes):
    lengths = np.array([9, 10, 10, 12, 200, 200, 200])
    plots.lengths_axes(axes, lengths, "Episode lengths")
    heights = [patch.get_height() for patch in axes.patches]
    assert sum(heights) == len(lengths)  # counts, not densities
    assert axes.get_xlabel() == "Episode length (steps)" and axes.get_ylabel() == "Episodes"
    assert whole(axes.get_yticks())


def _training(history: np.ndarray, threshold: float = 475.0):
    log = TrainingLog(threshold)
    for n in range(len(history)):
        log.record(float(10 + n), 10 + n)
    return log.result(0.0, param_history=history)


def test_training_weights_panels_name_each_cartpole_observation(drawn, tmp_path):
    figures = drawn
    history = np.random.default_rng(0).normal(size=(30, 4))
    plots.plot_training(_training(history), title="t", path=tmp_path / "t.png", env="CartPole-v1")
    score, hist, *weights = figures[0].axes
    assert "threshold 475" in [t.get_text() for t in score.get_legend().get_texts()]
    assert hist.get_title() == "Training episode lengths" and hist.get_ylabel() == "Episodes"
    assert [ax.get_title() for ax in weights] == [
        "cart position (m)", "cart velocity (m/s)", "pole angle (rad)",
        "pole angular velocity (rad/s)",
    ]  # fmt: skip
    assert [ax.get_ylabel() for ax in weights] == [
        "weight (per m)",
        "weight (per m/s)",
        "weight (per rad)",
        "weight (per rad/s)",
    ]
    assert all(ax.get_xlabel() == "Episode #" for ax in weights)
    legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in weights]
    assert legends == [["weight on x"], ["weight on x'"], ["weight on theta"], ["weight on theta'"]]
    assert np.array_equal(weights[2].get_lines()[0].get_ydata(), history[:, 2])


def test_per_action_weights_are_one_panel_per_observation_with_a_line_per_action(drawn, tmp_path):
    figures = drawn
    history = np.random.default_rng(1).normal(size=(12, 4, 2))  # reinforce's W
    plots.plot_training(_training(history), title="t", path=tmp_path / "t.png", env="CartPole-v0")
    weights = figures[0].axes[2:]
    assert len(weights) == 4
    texts = [t.get_text() for t in weights[3].get_legend().get_texts()]
    assert texts == ["push left", "push right"]
    assert np.array_equal(weights[3].get_lines()[1].get_ydata(), history[:, 3, 1])


def test_weights_of_another_env_are_numbered(drawn, tmp_path):
    figures = drawn
    history = np.zeros((5, 2))
    plots.plot_training(_training(history), title="t", path=tmp_path / "t.png",
                        env="MountainCar-v0")  # fmt: skip
    assert [ax.get_title() for ax in figures[0].axes[2:]] == ["obs[0]", "obs[1]"]
    assert plots.observation_labels("cartpole_rl/CartPoleSwingUp-v0") is not None


def test_evaluate_all_plot_prints_each_file_it_writes(capsys, tmp_path):
    from cartpole_rl.cli import main

    target = tmp_path / "scores.png"
    assert main(["evaluate", "--all", "--episodes", "2", "--plot", str(target)]) == 0
    out = capsys.readouterr().out.splitlines()
    printed = [line.removeprefix("figure: ") for line in out if line.startswith("figure: ")]
    agents = [line.split()[0] for line in out[3 : 3 + len(printed)]]  # the table's rows
    assert printed == [str(tmp_path / f"scores-{agent}.png") for agent in agents]
    assert sorted(map(str, tmp_path.iterdir())) == sorted(printed) and not target.exists()


@pytest.fixture(scope="module")
def small_benchmark():
    from cartpole_rl.benchmark import Plan, aggregate, run

    plan = {"agents": ["lqr", "hill-climbing"], "envs": ["CartPole-v0"], "seeds": 3,
            "eval": {"episodes": 10}, "budget": 40}  # fmt: skip
    results = run(Plan.from_dict(plan))
    return plan, results, aggregate(results)


def test_benchmark_seed_counts_have_whole_number_ticks(small_benchmark, drawn, tmp_path):
    from cartpole_rl.benchmark.figures import plot_to_solve

    _, results, summary = small_benchmark
    plot_to_solve(summary, results, "CartPole-v0", tmp_path / "t.png")
    [fig] = drawn
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_ylabel() for ax in visible] == ["seeds"]  # hill-climbing's; lqr controls
    assert all(whole(ax.get_yticks()) for ax in visible)


@pytest.mark.parametrize("description", ["", "Two agents, three seeds."])
def test_a_report_has_no_run_of_blank_lines_with_or_without_a_description(
    small_benchmark, tmp_path, description
):
    from cartpole_rl.benchmark import Plan, write_report
    from cartpole_rl.benchmark.runner import Results

    plan, results, summary = small_benchmark
    described = Results(Plan.from_dict({**plan, "description": description}), results.entries)
    text = write_report(summary, described, tmp_path / "r").read_text()
    head = "# Benchmark `plan`\n\n" + (f"{description}\n\n" if description else "") + "Made by "
    assert text.startswith(head)
    assert "\n\n\n" not in text and text.endswith("\n") and not text.endswith("\n\n")

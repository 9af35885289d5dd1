"""The notebook's training figures as TensorBoard images: ``train --tensorboard`` and sweeps."""

from __future__ import annotations

import io
import sys

import pytest

from cartpole_rl.cli import main
from cartpole_rl.runs import EvalSpec
from cartpole_rl.tensorboard import PNG_SIGNATURE
from cartpole_rl.tuning import SweepConfig, run_sweep

TAGS = {"train/figures/scores", "train/figures/episodes_to_solve"}


def _accumulator(run):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run), size_guidance={"images": 0, "scalars": 0})
    acc.Reload()
    return acc


def _check_images(run) -> None:
    """Both figures, once each, decodable PNGs of the header's size, at the last episode."""
    image_io = pytest.importorskip("matplotlib.image")
    acc = _accumulator(run)
    assert set(acc.Tags()["images"]) == TAGS
    last = acc.Scalars("train/episode_return")[-1].step
    for tag in TAGS:
        (image,) = acc.Images(tag)
        png = image.encoded_image_string
        assert png.startswith(PNG_SIGNATURE)
        assert image.width > 0 and image.height > 0
        pixels = image_io.imread(io.BytesIO(png), format="png")  # decodes
        assert pixels.shape == (image.height, image.width, 4)  # RGBA, as the summary says
        assert pixels.std() > 0  # something is drawn
        assert image.step == last


def test_train_writes_the_figures_as_images(tmp_path, capsys) -> None:
    pytest.importorskip("matplotlib")
    logdir = tmp_path / "tb"
    argv = ["train", "q-learning", "--env", "CartPole-v0", "--episodes", "60"]
    assert main([*argv, "--tensorboard", str(logdir)]) == 0
    capsys.readouterr()
    _check_images(logdir)
    assert _accumulator(logdir).Scalars("train/episode_return")[-1].step == 60


def test_without_matplotlib_training_writes_no_images(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    logdir = tmp_path / "tb"
    argv = ["train", "hill-climbing", "--env", "CartPole-v0", "--episodes", "20"]
    assert main([*argv, "--tensorboard", str(logdir)]) == 0
    capsys.readouterr()
    acc = _accumulator(logdir)
    assert acc.Tags()["images"] == [] and len(acc.Scalars("train/episode_return")) == 20


def _sweep(tmp_path, agent: str) -> list:
    config = SweepConfig(
        agents=[agent], trials=2, storage=str(tmp_path / "j.log"),
        tensorboard=str(tmp_path / "runs"), sampler="random", budgets={agent: 30},
        eval=EvalSpec(episodes=5), seed=0,
    )  # fmt: skip
    assert run_sweep(config).n_complete == 2
    (study,) = (tmp_path / "runs").iterdir()  # run names: list them, do not spell them
    runs = sorted(p for p in study.iterdir() if p.name.startswith("trial-"))
    assert len(runs) == 2
    return runs


def test_a_sweep_trial_run_holds_the_figures(tmp_path) -> None:
    pytest.importorskip("matplotlib")
    for run in _sweep(tmp_path, "hill-climbing"):
        _check_images(run)


def test_a_controller_trial_run_has_no_figures(tmp_path) -> None:
    pytest.importorskip("matplotlib")
    for run in _sweep(tmp_path, "lqr"):  # controllers do not train
        acc = _accumulator(run)
        assert acc.Tags()["images"] == [] and "train/episode_return" not in acc.Tags()["scalars"]

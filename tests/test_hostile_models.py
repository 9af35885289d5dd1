"""Hostile model files (``tests/hostile/corpus_models.py``) are refused by ``--load``: in one
line, exit 1 or 2, within the runner's timeout and under its peak-RSS limit, each in its own
child process (``hostile.runner.check_case``)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hostile import corpus_models
from hostile.runner import Case, check_case

pytest.importorskip("stable_baselines3")
pytest.importorskip("torchrl")


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Case]]:
    directory = tmp_path_factory.mktemp("hostile-models")
    return directory, {case.name: case for case in corpus_models.write_cases(directory)}


def _names() -> list[str]:
    """The case names, without writing the files (collection stays quick)."""
    agents = corpus_models
    sb3 = ["wide-net-arch", "data-n-envs", "observation-shape", "data-bomb"]
    sb3 += ["data-bomb-lying-header", "pth-bomb"]
    names = [f"{agent}-{case}" for agent in agents.SB3_AGENTS for case in sb3]
    names += ["sb3-ppo-params-n_envs", "sb3-dqn-params-buffer_size", "sb3-dqn-data-buffer-size"]
    names += ["torchrl-ppo-observation-shape", "torchrl-ppo-params-n_envs", "torchrl-ppo-pth-bomb"]
    names += ["torchrl-dqn-observation-shape", "torchrl-dqn-params-buffer_size"]
    names += ["torchrl-dqn-pth-bomb"]
    names += ["q-learning-npz-bomb", "q-learning-npy-header-claim", "q-learning-params-states"]
    names += ["sb3-ppo-huge-file", "sb3-ppo-30000-members"]
    names += [f"{agent}-{kind}" for agent in agents.LOAD_AGENTS for kind in ("fifo", "dev-zero")]
    return names


def test_every_case_is_listed(corpus: tuple[Path, dict[str, Case]]) -> None:
    assert sorted(corpus[1]) == sorted(_names())


@pytest.mark.parametrize("name", _names())
def test_hostile_model_is_refused(corpus: tuple[Path, dict[str, Case]], name: str) -> None:
    directory, cases = corpus
    check_case(cases[name], directory)

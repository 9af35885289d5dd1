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


# -- in-process: what the bounds still let through ----------------------------------------------
def test_sb3_policy_kwargs_forms_pass_and_others_are_refused() -> None:
    from cartpole_rl.agents.sb3_files import check_policy_kwargs
    from cartpole_rl.errors import UsageError

    check_policy_kwargs({"net_arch": [400, 300], "ortho_init": False}, "x")
    check_policy_kwargs({"net_arch": {"pi": [64], "vf": [256, 256]}}, "x")
    check_policy_kwargs({"optimizer_kwargs": {"eps": 1e-5}, "normalize_images": True}, "x")
    for bad, named in [
        ({"net_arch": [64] * 9}, "depth"),
        ({"net_arch": {"pi": [0]}}, "width"),
        ({"features_extractor_kwargs": {"features_dim": 10**9}}, "features_dim"),
        ({"optimizer_kwargs": {"x": [0] * 10**3}}, "plain values"),
        ({"n_quantiles": 10**9}, "does not take"),
    ]:
        with pytest.raises(UsageError, match=named):
            check_policy_kwargs(bad, "x")


def test_plain_sb3_dqn_with_gradient_steps_minus_one_loads(tmp_path: Path) -> None:
    """Only the numbers SB3 sizes buffers by are held to the params' ranges."""
    import stable_baselines3 as sb3

    from cartpole_rl.agents import get_spec

    model = sb3.DQN("MlpPolicy", "CartPole-v1", gradient_steps=-1, buffer_size=500, device="cpu")
    model.save(tmp_path / "plain.zip")
    assert get_spec("sb3-dqn").load(tmp_path / "plain.zip").model.gradient_steps == -1


def test_a_fifo_is_refused_in_process_without_blocking(tmp_path: Path) -> None:
    import os

    from cartpole_rl.agents import get_spec
    from cartpole_rl.errors import UsageError

    os.mkfifo(tmp_path / "model.zip")
    for agent in corpus_models.LOAD_AGENTS:  # each loader, called directly (no --load check)
        with pytest.raises(UsageError, match=f"{agent} model file .* is a FIFO"):
            get_spec(agent).load(tmp_path / "model.zip")


def test_a_model_file_over_the_limit_is_refused_unopened(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import os

    from cartpole_rl.agents.model_files import MODEL_FILE_LIMIT, read_model
    from cartpole_rl.errors import UsageError

    sparse = tmp_path / "huge.zip"
    with open(sparse, "wb") as handle:
        handle.truncate(MODEL_FILE_LIMIT + 1)  # sparse: no disk used

    def never(*args: object, **kwargs: object) -> int:
        raise AssertionError("opened")

    monkeypatch.setattr(os, "open", never)
    with pytest.raises(UsageError, match="larger than 67,108,864 bytes"):
        read_model(sparse, "sb3-ppo model file")

"""RL Baselines3 Zoo on our env ids and wrappers: ``examples/zoo/ppo.yml`` trains with
``python -m rl_zoo3.train --gym-packages cartpole_rl``; ``evaluate --load`` reads its zip."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
import yaml

from cartpole_rl.cli import main

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "examples" / "zoo" / "ppo.yml"
ENV_ID = "cartpole_rl/CartPole-v1"


def zoo_wrapper_class(dotted: str) -> type:
    """How rl_zoo3 (``rl_zoo3.utils.get_wrapper_class``) imports an ``env_wrapper`` entry."""
    module_name, class_name = dotted.rsplit(".", 1)
    return getattr(importlib.import_module(module_name), class_name)


def test_hyperparameter_file_names_our_env_and_wrapper() -> None:
    hyperparams = yaml.safe_load(CONF.read_text())
    assert list(hyperparams) == [ENV_ID]
    settings = hyperparams[ENV_ID]
    assert settings["env_wrapper"] == ["cartpole_rl.wrappers.SolvedCheck"]
    # rl_zoo3's own CartPole-v1 PPO entry
    assert settings["policy"] == "MlpPolicy"
    assert settings["learning_rate"] == "lin_0.001" and settings["clip_range"] == "lin_0.2"
    assert (settings["n_envs"], settings["n_steps"], settings["batch_size"]) == (8, 32, 256)

    import cartpole_rl  # noqa: F401  (what --gym-packages cartpole_rl imports)
    from cartpole_rl.wrappers import SolvedCheck

    assert ENV_ID in gym.registry
    assert zoo_wrapper_class(settings["env_wrapper"][0]) is SolvedCheck
    env = zoo_wrapper_class(settings["env_wrapper"][0])(gym.make(ENV_ID))  # as the zoo calls it
    env.reset(seed=0)
    assert env.threshold == 475.0
    env.close()


def test_rl_zoo3_wraps_our_env_from_the_file() -> None:
    from rl_zoo3.utils import get_wrapper_class

    from cartpole_rl.wrappers import SolvedCheck

    wrap = get_wrapper_class(yaml.safe_load(CONF.read_text())[ENV_ID])
    env = wrap(gym.make(ENV_ID))
    assert isinstance(env, SolvedCheck)
    env.close()


@pytest.mark.slow
def test_rl_zoo3_trains_on_our_env_and_evaluate_loads_its_zip(
    tmp_path: Path, capsys, monkeypatch
) -> None:
    logs = tmp_path / "logs"
    env = {
        **os.environ,
        "SDL_VIDEODRIVER": "dummy",
        "MPLBACKEND": "Agg",
        "WANDB_MODE": "disabled",
        "HF_HUB_OFFLINE": "1",
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    command = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID,
        "--gym-packages", "cartpole_rl", "-conf", str(CONF), "-n", "2048", "--seed", "0",
        "-f", str(logs), "--eval-freq", "-1", "--save-freq", "-1", "--device", "cpu",
        "--vec-env", "dummy", "--num-threads", "1",
    ]  # fmt: skip
    done = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True)

    assert done.returncode == 0, done.stderr[-3000:]
    run = logs / "ppo" / "cartpole_rl-CartPole-v1_1"
    assert f"Saving to {run}" in done.stdout
    zips = sorted(run.glob("*.zip"))
    assert [z.name for z in zips] == ["cartpole_rl-CartPole-v1.zip"]
    config = (run / "cartpole_rl-CartPole-v1" / "config.yml").read_text()
    assert "cartpole_rl.wrappers.SolvedCheck" in config  # the zoo read our file
    monitor = (run / "0.monitor.csv").read_text()
    assert '"env_id": "cartpole_rl/CartPole-v1"' in monitor

    from stable_baselines3.common import save_util

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("SB3 unpickled an entry of the data JSON")

    monkeypatch.setattr(save_util.cloudpickle, "loads", refuse)
    argv = ["evaluate", "sb3-ppo", "--load", str(zips[0]), "--env", ENV_ID, "--episodes", "5"]
    status = main([*argv, "--json"])

    out, err = capsys.readouterr()
    assert status == 0, err
    result = json.loads(out)
    assert result["env"] == ENV_ID and result["episodes"] == 5
    assert len(result["episode_returns"]) == 5 and all(r >= 1 for r in result["episode_returns"])
    params = result["params"]  # read from the zip: the zoo's settings from examples/zoo/ppo.yml
    assert (params["n_steps"], params["batch_size"], params["gamma"]) == (32, 256, 0.98)

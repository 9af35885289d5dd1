"""The built-in presets: named param sets over an agent's defaults, each with where it came from.

``zoo`` is what the framework agents default to: RL Baselines3 Zoo's CartPole-v1
hyperparameters (``hyperparams/*.yml`` of rl-zoo3), so it sets nothing over the defaults; but
``torchrl-dqn``'s defaults have gone on from it (:data:`ZOO_OVER_DEFAULTS`).
``tuned`` presets were found by this project's own sweeps (the file in ``sweeps/`` named in
``source``); ``measured`` says what they reach on seeds the sweep never used, and the command.

Example:
    >>> from cartpole_rl.agents import get_spec
    >>> get_spec("sb3-ppo").presets["zoo"].params
    {}
"""

from __future__ import annotations

from cartpole_rl.agents.registry import Preset, register_preset

_ZOO = {
    "sb3-ppo": "rl-zoo3 hyperparams/ppo.yml, CartPole-v1",
    "sb3-a2c": "rl-zoo3 hyperparams/a2c.yml, CartPole-v1",
    "sb3-dqn": "rl-zoo3 hyperparams/dqn.yml, CartPole-v1",
    "torchrl-ppo": "rl-zoo3 hyperparams/ppo.yml, CartPole-v1 (as sb3-ppo)",
    "torchrl-dqn": "rl-zoo3 hyperparams/dqn.yml, CartPole-v1 (as sb3-dqn, in torchrl's terms, "
    "made steadier: double DQN, a decayed learning rate, half the gradient steps)",
}

#: what a ``zoo`` preset sets over its agent's defaults: nothing, but for ``torchrl-dqn``, whose
#: defaults have since gone on from the zoo's DQN (issue 13: its training episodes pass the
#: solved rule); its ``zoo`` is the defaults it had before
ZOO_OVER_DEFAULTS: dict[str, dict[str, object]] = {
    "torchrl-dqn": {"buffer_size": 100_000, "eps_end": 0.02, "n_steps": 1},
}

_ZOO_SUMMARY = "RL Baselines3 Zoo's CartPole-v1 hyperparameters (the defaults)"
for _agent, _source in _ZOO.items():
    _over = ZOO_OVER_DEFAULTS.get(_agent, {})
    _summary = _ZOO_SUMMARY if not _over else "RL Baselines3 Zoo's CartPole-v1 hyperparameters"
    register_preset(_agent, Preset("zoo", _over, _summary, _source))

#: How a ``tuned`` preset was picked from its sweep: the study's 5 best trials re-run on
#: training seeds 10-12, the lowest median timesteps to a solved greedy checkpoint.
_PICKED = "the best of its sweep's 5 best trials re-run on training seeds 10-12"

#: ``sb3-ppo``'s tuned params; ``torchrl-ppo`` (the same PPO, the same params) takes them too
_PPO_TUNED = {
    "n_envs": 4,
    "n_steps": 32,
    "batch_size": 32,
    "gamma": 0.9943833642752669,
    "gae_lambda": 0.9982788453148695,
    "learning_rate": 0.0013636102351148598,
    "ent_coef": 5.8590045023774867e-08,
    "clip_range": 0.4,
    "n_epochs": 5,
    "max_grad_norm": 1.47809979231221,
    "net_arch": "tiny",
    "activation": "tanh",
    "schedule": "constant",
}

register_preset(
    "sb3-ppo",
    Preset(
        "tuned",
        _PPO_TUNED,
        f"fewest timesteps to a solved greedy policy on CartPole-v1; {_PICKED}",
        "sweeps/tuned-sb3-ppo.yaml",
        study_seed=0,
        trial=27,
        measured="greedy policy solved at a median of 5,090 timesteps (max 22,428; zoo: 15,642, "
        "max 28,017), training seeds 100-109, evaluation seeds 1000-1099: `python "
        "benchmarks/presets.py sb3-ppo --presets tuned zoo --seeds 100 10 --eval-stop`",
    ),
)

register_preset(
    "torchrl-ppo",
    Preset(
        "tuned",
        _PPO_TUNED,
        "sb3-ppo's tuned preset: the sweep tuned sb3-ppo, and torchrl-ppo takes the same params",
        "sweeps/tuned-sb3-ppo.yaml",
        study_seed=0,
        trial=27,
        measured="greedy policy solved at a median of 8,312 timesteps (max 18,211), training "
        "seeds 100-109, evaluation seeds 1000-1099: `python benchmarks/presets.py torchrl-ppo "
        "--presets tuned --seeds 100 10 --eval-stop`",
    ),
)

register_preset(
    "sb3-dqn",
    Preset(
        "tuned",
        {
            "gamma": 0.98,
            "learning_rate": 0.0006583875891772944,
            "batch_size": 64,
            "exploration_final_eps": 0.03018363676785264,
            "exploration_fraction": 0.05076742169054574,
            "target_update_interval": 10,
            "learning_starts": 500,
            "train_freq": 64,
            "gradient_steps": 128,
            "net_arch": "medium",
        },
        "fewest timesteps to a solved greedy policy on CartPole-v1, the median of 2 seeds a "
        "trial; the study's best trial, checked on training seeds 10-12 (median 9,247)",
        "sweeps/tuned-sb3-dqn.yaml",
        study_seed=0,
        trial=10,
        measured="greedy policy solved at a median of 10,630 timesteps (max 30,411; zoo: 32,226, "
        "max 35,222), training seeds 100-109, evaluation seeds 1000-1099: `python "
        "benchmarks/presets.py sb3-dqn --presets tuned zoo --seeds 100 10 --eval-stop`",
    ),
)

"""Numbers like ``5e-4`` are floats wherever YAML is read (PyYAML alone makes them strings)."""

from __future__ import annotations

import json

import yaml

from cartpole_rl.cli import main
from cartpole_rl.tuning.sweepfile import load_sweep_file


def test_plain_pyyaml_would_read_a_string() -> None:
    assert yaml.safe_load("5e-4") == "5e-4"  # the reason load_yaml exists


def test_set_value_in_exponent_form_is_a_float(capsys) -> None:
    assert main(["evaluate", "pid", "--set", "kp=1e1", "--episodes", "3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["params"]["kp"] == 10.0


def test_sweep_file_bounds_in_exponent_form(tmp_path) -> None:
    path = tmp_path / "lr.yaml"
    path.write_text(
        "trials: 2\nagents:\n  reinforce:\n    space:\n"
        "      learning_rate: {float: [1e-4, 1e-1], log: true}\n"
    )
    space = load_sweep_file(path)["spaces"]["reinforce"]["learning_rate"]
    assert (space.low, space.high) == (1e-4, 1e-1)

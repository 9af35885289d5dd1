import runpy
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_tour_runs_and_shows_results(capsys):
    runpy.run_path(str(EXAMPLES / "tour.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "lqr: mean 500.0" in out and "solved=True" in out
    assert "tour-lean on CartPole-v0" in out
    from cartpole_rl.agents import unregister_agent

    unregister_agent("tour-lean")

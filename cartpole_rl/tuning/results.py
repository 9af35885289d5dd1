"""What a sweep left in its storage: counts, best trials (or the Pareto front), the study run.

Example:
    >>> import optuna
    >>> study = optuna.create_study()
    >>> study.optimize(lambda t: t.suggest_float("x", 0, 1), n_trials=2)
    >>> trial_record(study.trials[0])["number"]
    0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from cartpole_rl.tuning.storage import describe_storage, optuna_tools_can_open

if TYPE_CHECKING:
    from cartpole_rl.tuning.config import SweepConfig


@dataclass
class SweepResult:
    """What a sweep left in its storage."""

    study: str
    storage: str
    objectives: list[tuple[str, str]]
    trials: int
    n_complete: int
    n_pruned: int
    n_failed: int
    per_agent: dict[str, int]
    best: list[dict[str, Any]]
    tensorboard: str | None
    interrupted: bool = False
    #: the signal that stopped the sweep (``"SIGINT"``, ``"SIGTERM"``), if one did
    stopped_by: str | None = None
    #: one objective: each agent's best value, best agent first (which agent does best)
    best_per_agent: dict[str, float | None] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["objectives"] = [{"metric": m, "direction": d} for m, d in self.objectives]
        out["optuna_dashboard"] = out["optuna_trials"] = None  # not for a grpc:// proxy
        if optuna_tools_can_open(self.storage):
            out["optuna_dashboard"] = f"optuna-dashboard {self.storage}"
            out["optuna_trials"] = (
                f"optuna trials --study-name '{self.study}' --storage {self.storage}"
            )
        out["tensorboard_command"] = (
            f"tensorboard --logdir {self.tensorboard}" if (self.tensorboard) else None
        )
        return out


def summarize(
    study: Any, config: SweepConfig, *, interrupted: bool = False, signum: int | None = None
) -> SweepResult:
    """The :class:`SweepResult` of ``study`` (best trials, counts); rewrites the study run.
    ``signum`` is the signal that interrupted it."""
    import signal

    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    done = [t for t in trials if t.state == TrialState.COMPLETE]
    per_agent: dict[str, int] = {}
    for trial in done:
        agent = trial.user_attrs.get("agent", "?")
        per_agent[agent] = per_agent.get(agent, 0) + 1
    objectives = list(config.goals())
    sign = -1.0 if objectives[0].direction == "maximize" else 1.0

    def rank(trial: Any) -> tuple[float, float, float, int]:
        # ties (many controllers reach 500) go to fewer training steps, then less wall time
        attrs = trial.user_attrs
        cost = attrs.get("train/timesteps")
        return (sign * trial.values[0], cost if cost is not None else math.inf,
                attrs.get("wall_time_s") or 0.0, trial.number)  # fmt: skip

    pool = done if len(objectives) == 1 else study.best_trials
    per_agent_best: dict[str, float | None] = {}
    if len(objectives) == 1:
        for trial in sorted(done, key=rank):  # the first trial of an agent is its best
            value = trial.values[0]
            per_agent_best.setdefault(trial.user_attrs.get("agent", "?"),
                                      value if math.isfinite(value) else None)  # fmt: skip
    best = sorted(pool, key=rank)[: 5 if len(objectives) == 1 else 10]
    tb = None
    if config.tensorboard:
        from cartpole_rl.tuning.writer import study_logdir, write_study_run

        write_study_run(config.tensorboard, config.study_name, trials, objectives)
        tb = str(study_logdir(config.tensorboard, config.study_name))
    return SweepResult(
        study=config.study_name,
        storage=describe_storage(config.storage),
        objectives=list(config.objectives),
        trials=config.trials,
        n_complete=len(done),
        n_pruned=sum(t.state == TrialState.PRUNED for t in trials),
        n_failed=sum(t.state == TrialState.FAIL for t in trials),
        per_agent=per_agent,
        best=[trial_record(t) for t in best],
        tensorboard=tb,
        interrupted=interrupted,
        stopped_by=signal.Signals(signum).name if interrupted and signum else None,
        best_per_agent=per_agent_best,
    )


def trial_record(trial: Any) -> dict[str, Any]:
    """A finished trial as plain data: number, agent, params, seed, values, metrics."""
    attrs = trial.user_attrs
    metrics = {k: v for k, v in attrs.items() if k.startswith(("eval/", "robust/", "train/"))}
    metrics["wall_time_s"] = attrs.get("wall_time_s")
    values = [v if math.isfinite(v) else None for v in (trial.values or [])]
    return {
        "number": trial.number,
        "agent": attrs.get("agent"),
        "params": attrs.get("params", {}),
        "seed": attrs.get("seed"),
        "values": values,
        "metrics": metrics,
    }

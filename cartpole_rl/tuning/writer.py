"""TensorBoard output of a sweep: one run per trial and one study-level run.

Layout (DESIGN.md): ``<logdir>/<study>/trial-<number>/`` per trial, written by one event
writer that is flushed and closed in ``finally``; ``<logdir>/<study>/study/`` holds the best
value so far per trial number. Each trial run carries the training curves (``train/...``), the
final metrics (``eval/...``, ``train/...``, ``wall_time_s``), a learner's training figures
(images ``train/figures/...``, :meth:`EpisodeWriter.add_figures`), ``trial/state`` (a scalar: 0
complete, 1 pruned, 2 failed; its name is the text ``trial/state_name``, another tag, as the
HParams view reads a metric's last value whatever its kind), and an hparams summary with the
same keys and value types in every trial, so TensorBoard's HParams view compares them. Pruned
and failed trials end with the hparams status ``STATUS_FAILURE``; complete ones with
``STATUS_SUCCESS``.

Run names are zero-padded so TensorBoard's run list sorts them: ``trial-0007``, with
:func:`run_width` digits (at least 4, more for a larger ``--trials``), a width recorded in the
study's user attribute :data:`RUN_WIDTH_ATTR` when the study is created, so a resumed study
keeps its names (a study made without it, outside a sweep, has the least width, 4).

``study_dirname`` turns any study name into one safe directory name, so ``../x`` or ``a/b``
never leaves the log directory.

Example:
    >>> import tempfile
    >>> root = tempfile.mkdtemp()
    >>> with TrialWriter(root, "doc study", 3, hparams={"kp": 2.0}, metrics=["eval/x"]) as w:
    ...     w.finish("COMPLETE", {"eval/x": 1.0})
    >>> sorted(p.name for p in (Path(root) / "doc_study").iterdir())
    ['trial-0003']
    >>> run_name(7, run_width(50_000)), run_name(7, study_run_width({}))
    ('trial-00007', 'trial-0007')
    >>> study_dirname("../../etc/passwd")
    'etc_passwd'
"""

from __future__ import annotations

import json
import math
import re
import shutil
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from cartpole_rl.tensorboard import EventWriter
from cartpole_rl.training.episode_writer import EpisodeWriter

#: ``trial/state`` scalar per Optuna state
STATE_CODES = {"COMPLETE": 0, "PRUNED": 1, "FAIL": 2}
#: metrics every trial run reports to the HParams view (besides the study's objectives)
HPARAM_METRICS = (
    "eval/mean_return",
    "eval/std_return",
    "eval/solved",
    "eval/success_rate",
    "train/episodes_to_solve",
    "train/timesteps",
    "train/episodes",
    "wall_time_s",
    "trial/state",
)
#: and those of a sweep with a robust evaluation (in every trial run of such a study)
ROBUST_HPARAM_METRICS = (
    "robust/mean_return",
    "robust/std_return",
    "robust/min_return",
    "robust/solved",
    "robust/success_rate",
)


#: the run of seed ``k`` of a trial with several seeds: ``trial-0007/seed-<k>``
SEED_RUN_PREFIX = "seed-"

#: study user attribute: the digits of its run names
RUN_WIDTH_ATTR = "tensorboard_run_width"
#: the least width of a new study's run names
MIN_RUN_WIDTH = 4


def run_width(trials: int) -> int:
    """The width of a new study's run numbers: ``max(4, digits of trials)``."""
    return max(MIN_RUN_WIDTH, len(str(max(int(trials), 0))))


def study_run_width(user_attrs: Mapping[str, Any]) -> int:
    """The width a study's runs use: recorded at its creation, or :data:`MIN_RUN_WIDTH` for a
    study without a (valid) record."""
    value = user_attrs.get(RUN_WIDTH_ATTR)
    if isinstance(value, int) and not isinstance(value, bool) and value >= MIN_RUN_WIDTH:
        return value
    return MIN_RUN_WIDTH


def run_name(number: int, width: int = MIN_RUN_WIDTH) -> str:
    """The TensorBoard run (directory) name of trial ``number``: ``trial-0007``."""
    return f"trial-{number:0{width}d}"


def study_dirname(study_name: str) -> str:
    """A directory name for ``study_name`` that cannot escape its parent directory."""
    name = re.sub(r"[\\/]+", "_", study_name)
    name = re.sub(r"\.{2,}", "_", name)
    name = re.sub(r"[^A-Za-z0-9._=+-]+", "_", name)
    name = re.sub(r"_{2,}", "_", name).strip("._ ")
    return name or "study"


def study_logdir(root: str | Path, study_name: str) -> Path:
    """``<root>/<safe study name>``, checked to lie inside ``root``."""
    base = Path(root).resolve()
    path = (base / study_dirname(study_name)).resolve()
    if base not in path.parents:
        raise ValueError(f"study directory {path} is outside {base}")
    return path


def _hparams_summaries(
    hparams: Mapping[str, Any],
    metrics: Sequence[str],
    domains: Mapping[str, Any] | None = None,
    group: str | None = None,
) -> list[Any]:
    """The experiment and session-start summaries, from TensorBoard's own ``hparams`` builders
    (``summary_v2``; the v1 ``summary`` module needs TensorFlow)."""
    from tensorboard.plugins.hparams import summary_v2 as hp

    infos = [
        hp.HParam(key, _domain((domains or {}).get(key), value)) for key, value in hparams.items()
    ]
    return [
        hp.hparams_config_pb(infos, [hp.Metric(m) for m in metrics]),
        hp.hparams_pb(dict(hparams), trial_id=group),
    ]


def _domain(domain: Any, value: Any) -> Any:
    """``(low, high)`` -> an interval, a list -> its values; every hparam gets its type."""
    from tensorboard.plugins.hparams import summary_v2 as hp

    if isinstance(domain, tuple) and not isinstance(value, bool | str):
        return hp.RealInterval(float(domain[0]), float(domain[1]))
    values = domain if isinstance(domain, list) else [value]
    try:
        return hp.Discrete(values)
    except (TypeError, ValueError):  # mixed types: the trial's value alone gives the type
        return hp.Discrete([value])


def _end_summary(state: str) -> Any:
    """The session-end summary with the trial's status (``summary_v2`` has no builder for it;
    this is what the v1 ``session_end_pb`` writes)."""
    from tensorboard.compat.proto.summary_pb2 import Summary
    from tensorboard.plugins.hparams import metadata
    from tensorboard.plugins.hparams.api_pb2 import Status
    from tensorboard.plugins.hparams.plugin_data_pb2 import HParamsPluginData, SessionEndInfo

    status = Status.STATUS_SUCCESS if state == "COMPLETE" else Status.STATUS_FAILURE
    end = SessionEndInfo(status=status, end_time_secs=time.time())
    meta = metadata.create_summary_metadata(HParamsPluginData(session_end_info=end))
    tag = metadata.SESSION_END_INFO_TAG
    return Summary(value=[Summary.Value(tag=tag, metadata=meta, tensor=metadata.NULL_TENSOR)])


def _is_events(path: Path) -> bool:
    return path.is_file() and path.name.startswith("events.out.tfevents")


def _clear_events(path: Path) -> None:
    """Remove a stale run (e.g. of a deleted study of the same name) before writing anew:
    a directory of event files only, and ``seed-<k>/`` runs of them (:meth:`TrialWriter.seed_run`).
    """
    if not path.is_dir():
        return
    for item in path.iterdir():
        seed_run = item.is_dir() and item.name.startswith(SEED_RUN_PREFIX)
        if not (_is_events(item) or (seed_run and all(map(_is_events, item.iterdir())))):
            return
    shutil.rmtree(path)


def _final_scalars(metrics: Mapping[str, Any]) -> list[Any]:
    """The numeric metrics of a run as summary values (namespaced tags and ``wall_time_s``)."""
    from tensorboard.compat.proto.summary_pb2 import Summary

    scalars = []
    for key, value in metrics.items():
        if isinstance(value, bool):
            value = float(value)
        numeric = isinstance(value, int | float) and math.isfinite(value)
        if numeric and ("/" in key or key == "wall_time_s"):
            scalars.append(Summary.Value(tag=key, simple_value=float(value)))
    return scalars


class _RunEventWriter(EventWriter):
    """An :class:`~cartpole_rl.tensorboard.EventWriter` whose ``close`` flushes and closes the
    file without an ``fsync``, as TensorBoard's own writers do: a trial's run is a view of what
    the study's storage holds (made durable there), and an ``fsync`` of each new file costs a
    sweep of controllers about as much as a trial's evaluation. A killed process loses nothing
    it wrote (the page cache); an OS crash can lose the last runs' events."""

    def close(self) -> None:
        if not self._file.closed:
            self._file.flush()
            self._file.close()


class TrialWriter:
    """The TensorBoard run of one trial; a context manager that always closes its file.

    Args:
        root: the ``--tensorboard`` directory.
        study_name: the study (sanitised into a directory name).
        number: the Optuna trial number.
        hparams: this trial's hparams (same keys and types in every trial of the study).
        metrics: metric tags the HParams view shows.
        text: extra text summaries (``trial/params`` ...).
        domains: per hparam, ``(low, high)`` or the list of its values (the HParams filters).
        width: digits of the run name (:func:`run_name`; the study's :func:`study_run_width`).
    """

    def __init__(
        self,
        root: str | Path,
        study_name: str,
        number: int,
        *,
        hparams: Mapping[str, Any],
        metrics: Iterable[str] = HPARAM_METRICS,
        text: Mapping[str, Any] | None = None,
        domains: Mapping[str, Any] | None = None,
        width: int = MIN_RUN_WIDTH,
    ) -> None:
        self.path = study_logdir(root, study_name) / run_name(number, width)
        _clear_events(self.path)
        self.writer = _RunEventWriter(self.path)
        self.step = 0
        self._finished = False
        self.episodes = EpisodeWriter(writer=self.writer)
        metric_tags = list(dict.fromkeys(metrics))
        group = f"{self.path.parent.name}/{self.path.name}"  # unique across studies
        for summary in _hparams_summaries(hparams, metric_tags, domains, group=group):
            self.writer.add_summary(summary, 0)
        for key, value in (text or {}).items():
            self.writer.add_text(key, value if isinstance(value, str) else json.dumps(value), 0)

    def __call__(self, progress: Any) -> None:
        """Episode callback: the training curves."""
        self.step = progress.episode
        self.episodes(progress)

    def add_figures(self, result: Any, title: str) -> bool:
        """The training figures as images (:meth:`EpisodeWriter.add_figures`)."""
        return self.episodes.add_figures(result, title)

    def seed_run(self, k: int) -> SeedRun:
        """The TensorBoard run of run ``k`` of a trial with several seeds: ``seed-<k>/`` in
        the trial's run (its training curves, figures, checks and final metrics); the trial's
        own run keeps the hparams, the aggregate metrics and the state."""
        return SeedRun(self, k)

    def finish(self, state: str, metrics: Mapping[str, Any]) -> None:
        """Write the final metrics and the trial's state (``COMPLETE``, ``PRUNED``, ``FAIL``):
        the scalars in one event (one summary of several values, as ``tf.summary`` merges)."""
        from tensorboard.compat.proto.summary_pb2 import Summary

        step = self.step
        scalars = _final_scalars({k: v for k, v in metrics.items() if not _is_seed_metric(k)})
        code = float(STATE_CODES.get(state, 2))
        scalars.append(Summary.Value(tag="trial/state", simple_value=code))
        self.writer.add_summary(Summary(value=scalars), step)
        self.writer.add_text("trial/state_name", state, step)
        self.writer.add_summary(_end_summary(state), step)
        self._finished = True

    def close(self, state: str = "FAIL") -> None:
        """Mark the trial ``state`` unless :meth:`finish` ran; flush and close the file."""
        try:
            if not self._finished:
                self.finish(state, {})
        finally:
            self.writer.close()

    def __enter__(self) -> TrialWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SeedRun(EpisodeWriter):
    """The TensorBoard run of one seed of a trial (:meth:`TrialWriter.seed_run`): an episode
    writer on ``<trial run>/seed-<k>/``; :meth:`close` writes the run's final metrics."""

    def __init__(self, trial: TrialWriter, k: int) -> None:
        super().__init__(writer=_RunEventWriter(trial.path / f"{SEED_RUN_PREFIX}{k}"))
        self.trial = trial

    def close(self, metrics: Mapping[str, Any] | None = None) -> None:
        """Write ``metrics`` (the run's) at its last episode; close the file."""
        from tensorboard.compat.proto.summary_pb2 import Summary

        try:
            scalars = _final_scalars(metrics or {})
            if scalars:
                self.writer.add_summary(Summary(value=scalars), self.step)
            self.trial.step = max(self.trial.step, self.step)
        finally:
            self.writer.close()


def _is_seed_metric(key: str) -> bool:
    """Whether ``key`` is one seed's metric (``seed<k>/...``, shown in that seed's run)."""
    head, _, _ = key.partition("/")
    return head.startswith("seed") and head[4:].isdigit()


def write_study_run(
    root: str | Path, study_name: str, trials: Sequence[Any], objectives: Sequence[Any]
) -> Path:
    """(Re)write ``<root>/<study>/study/``: per complete trial number, each objective's value
    (``study/value/<metric>``) and best value so far (``study/best/<metric>``)."""
    path = study_logdir(root, study_name) / "study"
    _clear_events(path)
    writer = EventWriter(path)
    try:
        best: list[float | None] = [None] * len(objectives)
        done = sorted((t for t in trials if t.state.name == "COMPLETE"), key=lambda t: t.number)
        for count, trial in enumerate(done, start=1):
            for i, (objective, value) in enumerate(zip(objectives, trial.values, strict=True)):
                better = max if objective.direction == "maximize" else min
                best[i] = value if best[i] is None else better(best[i], value)
                if math.isfinite(value):
                    writer.add_scalar(f"study/value/{objective.metric}", value, trial.number)
                current = best[i]
                if current is not None and math.isfinite(current):
                    writer.add_scalar(f"study/best/{objective.metric}", current, trial.number)
            writer.add_scalar("study/complete_trials", count, trial.number)
    finally:
        writer.close()
    return path

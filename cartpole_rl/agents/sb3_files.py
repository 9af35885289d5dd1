"""Reading Stable-Baselines3 zips without unpickling anything in them.

An SB3 zip holds a ``data`` JSON of the model's attributes and ``*.pth`` weights. Attributes
JSON cannot hold are stored as ``{":type:": ..., ":serialized:": <base64 cloudpickle>, ...}``
plus the object's JSON-able attributes (other attributes as their ``str``), and SB3's
``load_from_zip_file`` unpickles every such entry that ``custom_objects`` does not replace,
running whatever code the file's author put there. :class:`SB3Zip` reads the JSON with
``json`` alone, and :meth:`SB3Zip.custom_objects` builds a replacement for *every* serialized
entry, from those readable fields or the agent's own kwargs, or refuses the file
(:class:`~cartpole_rl.errors.UnsafeFileError`) before SB3 sees it. With all of them in
``custom_objects``, SB3's unpickler is never reached.

What SB3 2.9 serializes for PPO, A2C and DQN, and what replaces it:

- ``policy_class``: the algorithm's policy class (``policy_aliases``) of the same module and
  name (the name read from the method names SB3 lists, e.g. ``ActorCriticPolicy.__init__``).
- ``observation_space``, ``action_space``: ``Box`` (``dtype``, ``_shape``, ``low``, ``high``)
  or ``Discrete`` (``n``, ``start``, ``dtype``).
- ``policy_kwargs`` (serialized once it holds a class: ``activation_fn``, A2C's
  ``optimizer_class``): the same dict, each class looked up in a list of torch activations
  and optimizers and SB3 feature extractors.
- ``learning_rate``, ``clip_range``, ``clip_range_vf``: the same ``ConstantSchedule`` /
  ``LinearSchedule`` (``FloatSchedule``) from its fields; a schedule without readable fields
  (rl_zoo3's ``linear_schedule`` functions) is rebuilt from the agent's params.
- ``train_freq`` (DQN; a ``TrainFreq``, no readable fields): ``(frequency, unit)`` read from
  the pickle's opcodes without unpickling (``pickletools.genops``), else the agent's own.
- ``lr_schedule``, ``exploration_schedule``: ``None``; SB3's ``_setup_model`` rebuilds them
  from ``learning_rate`` and ``exploration_*``.
- ``rollout_buffer_class``, ``replay_buffer_class``: ``None``, SB3's default buffer.
- ``_last_obs``, ``_last_original_obs``, ``_last_episode_starts``, ``ep_info_buffer``,
  ``ep_success_buffer``: ``None``; state of the rollout in progress, which ``learn`` resets.

Anything else serialized is refused. Sizes come before any of that: the file's and its members'
(:mod:`~cartpole_rl.agents.model_files`), and those ``data`` declares for SB3 to build nets and
buffers of (:meth:`SB3Zip.check_sizes`, the spaces' shapes). A plain ``env`` entry is dropped
(SB3 would ``gym.make`` it, importing the module its id names). Weights: SB3 >= 2.8's
``load_from_zip_file`` reads every ``*.pth`` with ``torch.load(weights_only=True)``, which
builds tensors and plain data only; SB3 2.7 (the lowest we allow) reads them with
``weights_only=False``. :meth:`SB3Zip.check_weights` reads each with ``weights_only=True``
before SB3 sees the file (:func:`~cartpole_rl.agents.weights.load_weights`), so a hostile one
is refused by name on every SB3 version.
"""

from __future__ import annotations

import inspect
import io
import json
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cartpole_rl.agents.framework_common import (
    ACTION_COUNT,
    BUFFER_VALUES,
    LAYER_COUNT,
    LAYER_WIDTH,
    N_ENVS,
    OBSERVATION_SIZE,
)
from cartpole_rl.agents.model_files import (
    TEXT_LIMIT,
    check_declared,
    check_torch_file,
    open_zip,
    read_member,
    read_model,
)
from cartpole_rl.agents.params import AgentParams, ParamError
from cartpole_rl.agents.weights import load_weights
from cartpole_rl.errors import UnsafeFileError, UsageError, unsafe_file
from cartpole_rl.untrusted import shown

SERIALIZED = ":serialized:"
TYPE = ":type:"

#: state of the rollout in progress; SB3's ``learn`` rebuilds it when ``None``
_ROLLOUT_STATE = (
    *("_last_obs", "_last_original_obs", "_last_episode_starts"),
    *("ep_info_buffer", "ep_success_buffer"),
)
#: ``None`` makes SB3 pick its default buffer class / rebuild the schedule in _setup_model
_SET_UP_BY_SB3 = (
    *("rollout_buffer_class", "replay_buffer_class"),
    *("lr_schedule", "exploration_schedule"),
)
#: schedules the algorithm keeps as given
_SCHEDULES = ("learning_rate", "clip_range", "clip_range_vf")
_SPACES = ("observation_space", "action_space")
#: the numbers of ``data`` SB3 sizes its buffers by (checked before it builds them)
_SIZES = ("n_steps", "batch_size", "buffer_size", "n_envs")

_NAME = re.compile(r"[\w.]+")
_CLASS_REPR = re.compile(r"<class '([\w.]+)'>")
_METHOD_REPR = re.compile(r"<function ([\w.]+)\.\w+ at 0x[0-9a-fA-F]+>")
_NUMBER = r"([-+]?(?:[\d.]+(?:[eE][-+]?\d+)?|inf|nan))"
_CONSTANT_REPR = re.compile(rf"ConstantSchedule\(val={_NUMBER}\)")
_LINEAR_REPR = re.compile(
    rf"LinearSchedule\(start={_NUMBER}, end={_NUMBER}, end_fraction={_NUMBER}\)"
)
_UTILS = "stable_baselines3.common.utils."


class SB3Zip:
    """An SB3 zip read once into memory: its ``data`` JSON (nothing unpickled) and bytes.

    SB3 is then given :meth:`stream` (these same bytes), so what it loads is what was
    inspected, even if the file changes meanwhile. The file is bounded before anything of it
    is unpacked (:mod:`~cartpole_rl.agents.model_files`): a regular file of at most 64 MiB,
    at most 64 MiB unpacked, its ``data`` at most 1 MiB.

    Args:
        path: the zip; ``path + ".zip"`` too when ``path`` does not exist (as SB3 does).
        what: the start of the "not a saved model" message (``UsageError``).
        kind: what the file is, as the refusal of a file that is not a regular one or is too
            large names it (``"sb3-ppo model file"``).
    """

    def __init__(self, path: str | Path, what: str, kind: str = "model file") -> None:
        path = Path(path)
        if not path.exists() and Path(f"{path}.zip").exists():
            path = Path(f"{path}.zip")
        self.path = path
        self.what = what
        self.raw = read_model(path, kind)  # a regular file, at most MODEL_FILE_LIMIT bytes
        with open_zip(self.raw, what, limits={"data": TEXT_LIMIT}) as archive:
            text = (
                read_member(archive, "data", what, TEXT_LIMIT)
                if "data" in archive.namelist()
                else None
            )
        try:
            data = None if text is None else json.loads(text)
        except ValueError as error:  # JSON and UTF-8 errors
            raise UsageError(f"{what}: {type(error).__name__}: {str(error)[:200]}") from None
        if text is None:
            raise UsageError(f"{what}: it has no 'data' entry (not an SB3 zip).")
        if not isinstance(data, dict):
            raise UsageError(f"{what}: its 'data' entry is not a JSON object.")
        self.data: dict[str, Any] = data

    @property
    def metadata(self) -> dict[str, Any]:
        """The ``_cartpole_rl`` entry ``SB3Agent.save`` writes (``{}`` if none)."""
        meta = self.data.get("_cartpole_rl")
        return meta if isinstance(meta, dict) else {}

    def serialized(self) -> dict[str, dict[str, Any]]:
        """The entries SB3 would unpickle: key -> ``{":type:", ":serialized:", ...}``."""
        return {k: v for k, v in self.data.items() if isinstance(v, dict) and SERIALIZED in v}

    def policy_name(self) -> str:
        """The name of the saved policy class (``ActorCriticPolicy``), from its readable
        method names; ``"unknown"`` if they do not name one class."""
        entry = self.data.get("policy_class")
        if not isinstance(entry, dict):
            return str(entry) if isinstance(entry, str) and _NAME.fullmatch(entry) else "unknown"
        names = {
            match.group(1)
            for value in entry.values()
            if isinstance(value, str) and (match := _METHOD_REPR.fullmatch(value))
        }
        return names.pop() if len(names) == 1 else "unknown"

    def stream(self) -> io.BytesIO:
        """The zip's bytes, for SB3's ``load``."""
        return io.BytesIO(self.raw)

    # -- what replaces each pickled entry ----------------------------------------------
    def custom_objects(self, algo_class: Any, known: Mapping[str, Any]) -> dict[str, Any]:
        """A replacement for every serialized entry (SB3's ``custom_objects``).

        Args:
            algo_class: the SB3 algorithm (``PPO``, ...), for its ``policy_aliases``.
            known: the agent's SB3 constructor kwargs (``learning_rate``, ``clip_range``,
                ``train_freq``, ...), for entries whose readable fields do not say enough.

        Raises:
            UnsafeFileError: naming the first entry cartpole-rl cannot rebuild.
        """
        objects: dict[str, Any] = {"env": None} if "env" in self.data else {}
        for key, entry in self.serialized().items():
            objects[key] = self._rebuild(key, entry, algo_class, known)
        return objects

    def _rebuild(self, key: str, entry: dict[str, Any], algo_class: Any, known: Any) -> Any:
        if key in _ROLLOUT_STATE or key in _SET_UP_BY_SB3:
            return None
        if key == "policy_class":
            return self._policy_class(entry, algo_class)
        if key in _SPACES:
            return self._space(key, entry)
        if key == "policy_kwargs":
            return self._policy_kwargs(entry)
        if key in _SCHEDULES:
            schedule = _schedule(entry)
            if schedule is None and key in known:
                schedule = known[key]
            if schedule is not None:
                return schedule
        if key == "train_freq":
            train_freq = _train_freq(entry) or known.get(key)  # SB3 makes it a TrainFreq
            if train_freq is not None:
                return train_freq
        raise self._refuse(key, entry)

    def _refuse(self, key: str, entry: dict[str, Any], detail: str = "") -> UnsafeFileError:
        kind = _class_path(entry.get(TYPE))
        detail = detail or (f"a {kind}" if kind else "")
        return unsafe_file(self.path, key[:80], detail)

    def _policy_class(self, entry: dict[str, Any], algo_class: Any) -> Any:
        module, name = entry.get("__module__"), self.policy_name()
        for policy in algo_class.policy_aliases.values():
            if policy.__module__ == module and policy.__qualname__ == name:
                return policy
        shown = f"{module}.{name}" if isinstance(module, str) and _NAME.fullmatch(module) else name
        detail = f"class {shown}, not one of {algo_class.__name__}'s policies"
        raise self._refuse("policy_class", entry, detail)

    def _space(self, key: str, entry: dict[str, Any]) -> Any:
        from gymnasium import spaces

        kind = (_class_path(entry.get(TYPE)) or "").replace("gymnasium.", "gym.")
        try:
            if kind == "gym.spaces.discrete.Discrete":
                n, start = int(entry["n"]), int(entry.get("start", 0))
                check_declared(self.what, "action_space n", n, ACTION_COUNT)
                dtype = _dtype(entry.get("dtype", "int64"), "iu")
                if "dtype" not in inspect.signature(spaces.Discrete).parameters:
                    return spaces.Discrete(n, start=start)  # gymnasium < 1.2: always int64
                return spaces.Discrete(n, start=start, dtype=dtype)
            if kind == "gym.spaces.box.Box":
                dtype = _dtype(entry["dtype"], "fiu")
                shape = _shape(entry["_shape"], self.what)
                low, high = (_array(entry[bound], shape, dtype) for bound in ("low", "high"))
                return spaces.Box(low, high, shape=shape, dtype=dtype)
        except (KeyError, TypeError, ValueError, AssertionError) as error:  # gymnasium asserts
            detail = f"a space whose fields do not read: {str(error)[:80]}"
            raise self._refuse(key, entry, detail) from None
        raise self._refuse(key, entry)

    def _policy_kwargs(self, entry: dict[str, Any]) -> dict[str, Any]:
        if entry.get(TYPE) != "<class 'dict'>":
            raise self._refuse("policy_kwargs", entry)
        classes = _known_classes()
        kwargs: dict[str, Any] = {}
        for name, value in entry.items():
            if name in (TYPE, SERIALIZED):
                continue
            if isinstance(value, str):  # a non-JSON value, as its str()
                path = _class_path(value)
                if path not in classes:
                    shown = f"{name}={path}" if path else f"{name[:40]!r}"
                    raise self._refuse("policy_kwargs", entry, shown)
                value = classes[path]
            kwargs[name] = value
        return kwargs

    # -- sizes --------------------------------------------------------------------------
    def check_sizes(self, params: type[AgentParams]) -> None:
        """Refuse sizes past their valid ranges before SB3 builds a net or a buffer from them:
        the sizes of ``data`` that SB3 allocates by (``n_steps``, ``batch_size``,
        ``buffer_size``, ``n_envs``) against the ranges of the fields of ``params`` of those
        names (``n_envs``: :data:`~cartpole_rl.agents.framework_common.N_ENVS` where
        ``params`` has none), the buffer they make (frames x observation size), and
        ``policy_kwargs`` (:func:`check_policy_kwargs`). Other numbers (``gradient_steps=-1``
        of a plain SB3 DQN) are SB3's to judge: they size nothing a load builds.

        Raises:
            ParamError: a size outside its field's range (the standard one line).
            UsageError: any other size too large, or a ``policy_kwargs`` SB3 would not build.
        """
        fields = params.defaults()
        sizes = {k: self.data[k] for k in _SIZES if k in self.data and _is_number(self.data[k])}
        for key, value in sizes.items():
            if key in fields:
                try:
                    params.from_mapping({key: value})
                except ParamError as error:
                    raise error.within(self.what) from None
        n_envs = check_declared(self.what, "n_envs", self.data.get("n_envs", 1), N_ENVS)
        frames = int(sizes.get("buffer_size", sizes.get("n_steps", 1) * n_envs))
        entry = self.data.get("observation_space")
        shape = entry.get("_shape", ()) if isinstance(entry, dict) else ()
        size = math.prod(_shape(shape, self.what)) if isinstance(shape, list) else 1
        check_declared(
            self.what, "buffer (frames x observation size)", frames * size, BUFFER_VALUES
        )
        kwargs = self.data.get("policy_kwargs")
        if isinstance(kwargs, dict):
            check_policy_kwargs(kwargs, self.what)

    # -- weights ------------------------------------------------------------------------
    def check_weights(self) -> None:
        """Read every ``*.pth`` in the zip with ``torch.load(weights_only=True)``.

        Raises:
            UnsafeFileError: one of them holds pickled objects other than tensors and plain
                data (named in the message).
            UsageError: one of them does not read at all.
        """
        with open_zip(self.raw, self.what) as archive:
            for info in archive.infolist():
                if os.path.splitext(info.filename)[1] != ".pth":
                    continue
                raw = read_member(archive, info.filename, self.what)
                check_torch_file(raw, f"{self.what}: its {info.filename[:80]!r}")
                try:
                    load_weights(io.BytesIO(raw), file=self.path, entry=info.filename)
                except UnsafeFileError:
                    raise
                except Exception as error:  # noqa: BLE001 - any unreadable weights: one message
                    raise UsageError(
                        f"{self.what}: its {info.filename[:80]!r} does not read "
                        f"({type(error).__name__}: {str(error)[:200]})."
                    ) from None


def _class_path(text: Any) -> str | None:
    """``"torch.nn.modules.activation.Tanh"`` from ``"<class '...Tanh'>"``, else ``None``."""
    match = _CLASS_REPR.fullmatch(text) if isinstance(text, str) else None
    return match.group(1) if match else None


def _known_classes() -> dict[str, type]:
    """The classes a ``policy_kwargs`` entry may name: ``module.qualname`` -> class."""
    import torch
    from stable_baselines3.common import torch_layers
    from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike

    nn, optim = torch.nn, torch.optim
    classes: list[type] = [
        *(nn.Tanh, nn.ReLU, nn.LeakyReLU, nn.ELU, nn.SELU, nn.GELU, nn.SiLU, nn.Sigmoid),
        *(nn.Softplus, nn.Mish, nn.Identity),
        *(optim.Adam, optim.AdamW, optim.RMSprop, optim.SGD, RMSpropTFLike),
        *(torch_layers.FlattenExtractor, torch_layers.NatureCNN, torch_layers.CombinedExtractor),
    ]
    return {f"{c.__module__}.{c.__qualname__}": c for c in classes}


def _dtype(text: Any, kinds: str) -> np.dtype[Any]:
    """A numeric dtype from its name (``"float32"``), of one of ``kinds``."""
    if not isinstance(text, str) or not re.fullmatch(r"[a-z]+\d*", text):
        raise ValueError(f"dtype {str(text)[:40]!r}")
    dtype = np.dtype(text)
    if dtype.kind not in kinds:
        raise ValueError(f"dtype {text!r}")
    return dtype


def _array(text: Any, shape: tuple[int, ...], dtype: np.dtype[Any]) -> np.ndarray:
    """An array of ``shape`` from numpy's ``str`` of it (``"[-4.8 -inf 0.41887903 -inf]"``)."""
    if not isinstance(text, str):
        raise TypeError(f"bounds {str(text)[:40]!r}")
    values = [float(token) for token in text.replace("[", " ").replace("]", " ").split()]
    if len(values) != math.prod(shape):
        raise ValueError(f"{len(values)} bounds for shape {shape}")
    return np.array(values, dtype=np.float64).reshape(shape).astype(dtype)


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(f"{value!r} is not a number")
    return float(value)


def _train_freq(entry: dict[str, Any]) -> tuple[int, str] | None:
    """``(frequency, unit)`` of a pickled ``TrainFreq``, which has no readable fields.

    Read from the pickle's opcodes with ``pickletools.genops``, which only tokenizes: nothing
    is imported, built or called. Anything but the plain stream SB3 writes
    (``TrainFreq(<int>, TrainFrequencyUnit(<"step"|"episode">))``) gives ``None``.
    """
    import base64
    import pickletools

    text = entry.get(SERIALIZED)
    if _class_path(entry.get(TYPE)) != "stable_baselines3.common.type_aliases.TrainFreq":
        return None
    try:
        ops = list(pickletools.genops(base64.b64decode(str(text)[:2000], validate=True)))
    except ValueError:  # binascii.Error and malformed pickles
        return None
    strings = [arg for op, arg, _ in ops if op.name.endswith("UNICODE")]
    ints = [arg for op, arg, _ in ops if op.name in ("BININT", "BININT1", "BININT2", "LONG1")]
    globals_ = sum(op.name == "STACK_GLOBAL" for op, _, _ in ops)
    expected = ["stable_baselines3.common.type_aliases", "TrainFreq", "TrainFrequencyUnit"]
    if strings[:3] != expected or len(strings) != 4 or globals_ != 2 or len(ints) != 1:
        return None
    unit, frequency = strings[3], ints[0]
    if unit not in ("step", "episode") or not isinstance(frequency, int) or frequency < 1:
        return None
    return frequency, unit


def _schedule(entry: dict[str, Any]) -> Any:
    """The SB3 schedule an entry's readable fields describe exactly, else ``None``."""
    from stable_baselines3.common.utils import ConstantSchedule, FloatSchedule, LinearSchedule

    kind = _class_path(entry.get(TYPE))
    try:
        if kind == _UTILS + "ConstantSchedule":
            return ConstantSchedule(_number(entry["val"]))
        if kind == _UTILS + "LinearSchedule":
            start, end, fraction = (_number(entry[k]) for k in ("start", "end", "end_fraction"))
            return LinearSchedule(start, end, fraction)
        if kind == _UTILS + "FloatSchedule":
            text = entry.get("value_schedule")
            text = text if isinstance(text, str) else ""
            if match := _CONSTANT_REPR.fullmatch(text):
                return FloatSchedule(ConstantSchedule(float(match.group(1))))
            if match := _LINEAR_REPR.fullmatch(text):
                return FloatSchedule(LinearSchedule(*(float(g) for g in match.groups())))
    except (KeyError, TypeError, ValueError):
        return None
    return None


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _shape(value: Any, what: str) -> tuple[int, ...]:
    """A space's ``_shape``, each number and their product checked (at most 8 dimensions)."""
    if not isinstance(value, list | tuple) or len(value) > 8:
        raise UsageError(f"{what}: its observation shape {shown(value)} is not 0-8 numbers.")
    shape = tuple(check_declared(what, "observation shape", n, OBSERVATION_SIZE) for n in value)
    check_declared(what, "observation size", math.prod(shape), OBSERVATION_SIZE)
    return shape


#: what SB3's ``ActorCriticPolicy`` and ``DQNPolicy`` take besides the spaces and schedule
_POLICY_KWARGS = (
    *("net_arch", "activation_fn", "ortho_init", "use_sde", "log_std_init", "full_std"),
    *("use_expln", "squash_output", "features_extractor_class", "features_extractor_kwargs"),
    *("share_features_extractor", "normalize_images", "optimizer_class", "optimizer_kwargs"),
)
_SCALAR = (bool, int, float, str, type(None))


def check_policy_kwargs(kwargs: Mapping[str, Any], what: str) -> None:
    """Refuse a ``policy_kwargs`` (plain or a serialized entry's readable fields) that names
    a keyword SB3's policies do not take, or nets past
    :data:`~cartpole_rl.agents.framework_common.LAYER_COUNT` layers of
    :data:`~cartpole_rl.agents.framework_common.LAYER_WIDTH` units.

    Example:
        >>> check_policy_kwargs({"net_arch": {"pi": [64, 64], "vf": [64]}}, "x")
        >>> check_policy_kwargs({"net_arch": [12000, 12000]}, "'w.zip' is not a model")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: 'w.zip' is not a model: its policy_kwargs net_arch width must be an integer in [1, 1024], but got 12000.
    """  # noqa: E501
    for key, value in kwargs.items():
        if key in (TYPE, SERIALIZED):
            continue
        if key not in _POLICY_KWARGS:
            raise UsageError(
                f"{what}: its policy_kwargs has {key[:40]!r}, which SB3 does not take."
            )
        if key == "net_arch":
            nets = value.values() if isinstance(value, dict) else [value]
            for layers in nets:
                if not isinstance(layers, list):
                    raise UsageError(f"{what}: its policy_kwargs net_arch is not lists of widths.")
                check_declared(what, "policy_kwargs net_arch depth", len(layers), LAYER_COUNT)
                for width in layers:
                    check_declared(what, "policy_kwargs net_arch width", width, LAYER_WIDTH)
        elif isinstance(value, dict):  # features_extractor_kwargs, optimizer_kwargs
            if len(value) > 16 or not all(isinstance(v, _SCALAR) for v in value.values()):
                raise UsageError(f"{what}: its policy_kwargs {key} is not a few plain values.")
            if "features_dim" in value:
                check_declared(what, "features_dim", value["features_dim"], LAYER_WIDTH)
        elif not isinstance(value, _SCALAR):
            raise UsageError(f"{what}: its policy_kwargs {key} is not a plain value.")

"""Hostile model files for ``--load``: each one built here from a small saved model, by hand.

Memory: nets and buffers of sizes the file declares (``net_arch`` [12000, 12000], an
observation of 3,000,000 numbers, ``n_envs`` and ``buffer_size`` of 10**12), zip bombs (an SB3
``data`` that unpacks to 1.6 GB from 1.6 MB, with an honest or a lying header; a torch record,
in an SB3 zip's ``policy.pth`` or a torchrl ``.pt``, that unpacks to 3.4 GB and that the
pickle declares as a float tensor of that size; an ``.npz`` array of 3.2 GB, or whose ``.npy``
header claims it), a model file of 100 MB (sparse), a zip listing 30,000 members, and a Q-table
of 64**6 states. Not files: a FIFO (``open`` blocks for ever) and ``/dev/zero`` (reads for
ever). Each is refused by ``cartpole-rl evaluate AGENT --load FILE`` in one line.

The bombs are built without ever holding what they unpack to: a raw deflate segment of 1 MiB of
one byte, ended by a full flush (so the next segment starts on a byte boundary and refers to
nothing before it), repeated; the headers' CRC is left 0, as zipfile and torch check it only
after inflating the whole member.
"""

from __future__ import annotations

import io
import json
import os
import struct
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hostile.runner import Case

MiB = 1 << 20
SB3_AGENTS = ("sb3-ppo", "sb3-dqn")
TORCHRL_AGENTS = ("torchrl-ppo", "torchrl-dqn")
LOAD_AGENTS = (*SB3_AGENTS, *TORCHRL_AGENTS, "q-learning")
SUFFIX = {"sb3-ppo": "zip", "sb3-dqn": "zip", "torchrl-ppo": "pt", "torchrl-dqn": "pt"}


# -- writing zips by hand (members whose headers say what we choose) ---------------------------
@dataclass(frozen=True)
class Member:
    """One zip member: ``payload`` as stored, ``size`` what its headers say it unpacks to."""

    name: str
    payload: bytes
    size: int
    crc: int = 0
    method: int = zipfile.ZIP_STORED


def stored(name: str, data: bytes) -> Member:
    return Member(name, data, len(data), zlib.crc32(data))


def _segment(data: bytes) -> bytes:
    """``data`` as raw deflate blocks that end on a byte boundary, the stream left open."""
    compressor = zlib.compressobj(9, zlib.DEFLATED, -15)
    return compressor.compress(data) + compressor.flush(zlib.Z_FULL_FLUSH)


def deflated_bomb(name: str, prefix: bytes, fill: int, mib: int, size: int | None = None) -> Member:
    """``prefix`` then ``mib`` MiB of the byte ``fill``, deflated (~1 KB a MiB); the headers
    say it unpacks to ``size`` (default: honestly, the whole)."""
    payload = _segment(prefix) + _segment(bytes([fill]) * MiB) * mib
    payload += zlib.compressobj(9, zlib.DEFLATED, -15).flush()  # the final, empty block
    whole = len(prefix) + mib * MiB
    return Member(name, payload, whole if size is None else size, 0, zipfile.ZIP_DEFLATED)


def zip_bytes(members: list[Member]) -> bytes:
    """A zip of ``members``: local headers, data, central directory, end record (no zip64)."""
    out, directory = io.BytesIO(), io.BytesIO()
    for m in members:
        name = m.name.encode()
        fields = (20, 0, m.method, 0, 0x21, m.crc, len(m.payload), m.size, len(name), 0)
        offset = out.tell()
        out.write(struct.pack("<4s5H3L2H", b"PK\x03\x04", *fields) + name + m.payload)
        central = (b"PK\x01\x02", 20, *fields, 0, 0, 0, 0, offset)
        directory.write(struct.pack("<4s6H3L5H2L", *central) + name)
    listing = directory.getvalue()
    count = len(members)
    end = struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, count, count, len(listing), out.tell(), 0)
    return out.getvalue() + listing + end


def write_zip(path: Path, members: list[Member]) -> Path:
    path.write_bytes(zip_bytes(members))
    return path


def members_of(source: Path | io.BytesIO) -> list[Member]:
    with zipfile.ZipFile(source) as archive:
        return [stored(name, archive.read(name)) for name in archive.namelist()]


def replaced(members: list[Member], *new: Member) -> list[Member]:
    names = {m.name for m in new}
    return [m for m in members if m.name not in names] + list(new)


# -- the hostile contents --------------------------------------------------------------------
def _sb3_data(path: Path) -> dict[str, Any]:
    with zipfile.ZipFile(path) as archive:
        return json.loads(archive.read("data"))


def with_data(good: Path, target: Path, change: dict[str, Any]) -> Path:
    data = {**_sb3_data(good), **change}
    return write_zip(target, replaced(members_of(good), stored("data", json.dumps(data).encode())))


def torch_bomb(content: dict[str, Any], mib: int = 3243) -> bytes:
    """``torch.save(content)`` whose one tensor (77 float32s) is patched into a float tensor
    of ``mib`` MiB (3.4 GB): its size and storage numel in the pickle, its record deflated."""
    import torch

    buffer = io.BytesIO()
    torch.save(content, buffer)
    numel = mib * MiB // 4
    out = []
    for m in members_of(buffer):
        if m.name.endswith("/data.pkl"):
            assert m.payload.count(b"KM") == 2, "the 77 of the size and of the storage"
            out.append(stored(m.name, m.payload.replace(b"KM", b"J" + struct.pack("<i", numel))))
        elif m.name.endswith("/data/0"):
            out.append(deflated_bomb(m.name, b"", 0, mib))
        else:
            out.append(m)
    return zip_bytes(out)


def _good_models(directory: Path) -> dict[str, Path]:
    """An untrained saved model of each agent (built in-process: quick, nothing trained)."""
    from cartpole_rl import make_agent

    good = directory / "good"
    good.mkdir(exist_ok=True)
    suffix = {**SUFFIX, "q-learning": "npz"}
    return {
        name: make_agent(name, seed=0).save(good / f"{name}.{suffix[name]}") for name in LOAD_AGENTS
    }


def _case(name: str, agent: str, file: str, names: str | None, **kwargs: Any) -> Case:
    args = ("evaluate", agent, "--load", file, "--episodes", "1")
    return Case(name=name, args=args, names=names, **kwargs)


def _sb3_cases(directory: Path, agent: str, good: Path) -> list[Case]:
    data = _sb3_data(good)
    members = members_of(good)
    text = json.dumps(data).encode()
    tag = agent.removeprefix("sb3-")
    wide = with_data(
        good, directory / f"{tag}-wide.zip", {"policy_kwargs": {"net_arch": [12000, 12000]}}
    )
    envs = with_data(good, directory / f"{tag}-n-envs.zip", {"n_envs": 10**12})
    big = {"n_envs": 10**12} if agent == "sb3-ppo" else {"buffer_size": 10**12}
    meta = {"_cartpole_rl": {"agent": agent, "params": big}}
    meta_envs = with_data(good, directory / f"{tag}-meta-n-envs.zip", meta)
    space = {**data["observation_space"], "_shape": [3_000_000]}
    obs = with_data(good, directory / f"{tag}-obs.zip", {"observation_space": space})
    honest = deflated_bomb("data", text[:-1], ord(" "), 1600)  # then "}" never comes
    bomb = write_zip(directory / f"{tag}-data-bomb.zip", replaced(members, honest))
    lying = Member("data", honest.payload, len(text), zlib.crc32(text[:-1] + b" "), honest.method)
    liar = write_zip(directory / f"{tag}-data-liar.zip", replaced(members, lying))
    weights = stored("policy.pth", torch_bomb({"w": _tensor77()}))
    pth = write_zip(directory / f"{tag}-pth-bomb.zip", replaced(members, weights))
    cases = [
        _case(f"{agent}-wide-net-arch", agent, wide.name, "net_arch width"),
        _case(f"{agent}-data-n-envs", agent, envs.name, "n_envs"),
        _case(f"{agent}-params-{next(iter(big))}", agent, meta_envs.name, next(iter(big))),
        _case(f"{agent}-observation-shape", agent, obs.name, "observation shape"),
        _case(f"{agent}-data-bomb", agent, bomb.name, "'data' unpacks to"),
        _case(f"{agent}-data-bomb-lying-header", agent, liar.name, "data"),
        _case(f"{agent}-pth-bomb", agent, pth.name, "'archive/data/0' unpacks to"),
    ]
    if agent == "sb3-dqn":
        buffer = with_data(good, directory / f"{tag}-buffer.zip", {"buffer_size": 10**12})
        cases.append(_case(f"{agent}-data-buffer-size", agent, buffer.name, "buffer_size"))
    return cases


def _tensor77() -> Any:
    import torch

    return torch.zeros(77)


def _torchrl_cases(directory: Path, agent: str, good: Path) -> list[Case]:
    import torch

    saved = torch.load(good, weights_only=True)
    tag = agent.removeprefix("torchrl-")
    obs = directory / f"{tag}-obs.pt"
    torch.save({**saved, "observation_shape": [3_000_000]}, obs)
    big = {"n_envs": 10**12} if agent == "torchrl-ppo" else {"buffer_size": 10**12}
    params = directory / f"{tag}-params.pt"
    torch.save({**saved, "params": {**saved["params"], **big}}, params)
    net = next(iter(saved["state_dicts"]))
    bomb = directory / f"{tag}-pth-bomb.pt"
    bomb.write_bytes(torch_bomb({**saved, "state_dicts": {net: {"0.weight": _tensor77()}}}))
    return [
        _case(f"{agent}-observation-shape", agent, obs.name, "observation_shape"),
        _case(f"{agent}-params-{next(iter(big))}", agent, params.name, next(iter(big))),
        _case(f"{agent}-pth-bomb", agent, bomb.name, "'archive/data/0' unpacks to"),
    ]


def _npz_cases(directory: Path, good: Path) -> list[Case]:
    import numpy as np
    from numpy.lib import format as npy

    members = members_of(good)
    shape = (200_000_000, 2)  # 3.2 GB of float64
    header = io.BytesIO()
    npy.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": shape})
    honest = deflated_bomb("array/q.npy", header.getvalue(), 0, 3052)
    bomb = write_zip(directory / "q-bomb.npz", replaced(members, honest))
    claim = stored("array/q.npy", header.getvalue() + bytes(64))
    claims = write_zip(directory / "q-claims.npz", replaced(members, claim))
    with np.load(good) as arrays:
        meta = json.loads(str(arrays["meta"][()]))
    six = {"bins": [64] * 6, "low": [-1.0] * 6, "high": [1.0] * 6}
    meta["params"] = {**meta["params"], **six}
    params = stored("meta.npy", _npy(np.array(json.dumps(meta))))
    states = write_zip(directory / "q-states.npz", replaced(members, params))
    return [
        _case("q-learning-npz-bomb", "q-learning", bomb.name, "'array/q.npy' unpacks to"),
        _case("q-learning-npy-header-claim", "q-learning", claims.name, "claims shape"),
        _case("q-learning-params-states", "q-learning", states.name, "states"),
    ]


def _npy(array: Any) -> bytes:
    from numpy.lib import format as npy

    buffer = io.BytesIO()
    npy.write_array(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def _not_files(directory: Path) -> list[Case]:
    fifo = directory / "model.fifo"
    if not fifo.exists():
        os.mkfifo(fifo)
    sparse = directory / "huge.zip"
    with open(sparse, "wb") as handle:
        handle.truncate(100 * MiB)  # sparse: no disk taken
    many = write_zip(directory / "many.zip", [stored(f"m{i:027d}", b"") for i in range(30_000)])
    cases = [
        _case("sb3-ppo-huge-file", "sb3-ppo", sparse.name, "larger than 67,108,864 bytes"),
        _case("sb3-ppo-30000-members", "sb3-ppo", many.name, "list of members"),
    ]
    for agent in LOAD_AGENTS:
        cases.append(_case(f"{agent}-fifo", agent, fifo.name, "FIFO", timeout=30))
        cases.append(_case(f"{agent}-dev-zero", agent, "/dev/zero", "character device", timeout=30))
    return cases


def write_cases(directory: Path) -> list[Case]:
    """Write every hostile model file into ``directory``; the cases that load them."""
    good = _good_models(directory)
    cases = [case for agent in SB3_AGENTS for case in _sb3_cases(directory, agent, good[agent])]
    for agent in TORCHRL_AGENTS:
        cases += _torchrl_cases(directory, agent, good[agent])
    return cases + _npz_cases(directory, good["q-learning"]) + _not_files(directory)

"""Outputs into a missing or unwritable directory are refused before any work starts."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from cartpole_rl.cli import main

#: a directory nobody may write in, root included (sysfs)
READ_ONLY = Path("/sys")


def _read_only_available() -> bool:
    try:
        with tempfile.NamedTemporaryFile(dir=READ_ONLY):
            return False
    except OSError:
        return True


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "cem", "--episodes", "1", "--save", "{missing}/q.npz"],
        ["train", "cem", "--episodes", "1", "--plot", "{missing}/q.png"],
        ["train", "cem", "--episodes", "1", "--tensorboard", "{file}"],
        ["evaluate", "lqr", "--plot", "{missing}/x.png"],
        ["sweep", "--agent", "lqr", "--trials", "1", "--export-best", "{missing}/b.yaml"],
        ["replay", "--agent", "lqr", "--record", "{missing}/e.jsonl"],
        ["replay", "--agent", "lqr", "--video", "{missing}/e.gif"],
    ],
)
def test_a_missing_directory_is_refused_before_the_work(tmp_path, capsys, argv) -> None:
    (tmp_path / "a-file").write_text("")
    values = {"missing": str(tmp_path / "no" / "such"), "file": str(tmp_path / "a-file")}
    argv = [a.format(**values) for a in argv]
    if argv[0] == "sweep":
        argv += ["--storage", str(tmp_path / "j.log"), "--tensorboard", "none"]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and ("does not exist" in err or "not a directory" in err), err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "j.log").exists()  # the sweep never opened its storage


@pytest.mark.skipif(not _read_only_available(), reason="no read-only directory on this machine")
@pytest.mark.parametrize(
    "argv",
    [
        ["train", "cem", "--episodes", "1", "--save", f"{READ_ONLY}/q.npz"],
        ["train", "cem", "--episodes", "1", "--tensorboard", f"{READ_ONLY}/tb"],
        ["sweep", "--agent", "lqr", "--trials", "1", "--tensorboard", f"{READ_ONLY}/tb"],
    ],
)
def test_a_read_only_directory_is_refused_before_the_work(tmp_path, capsys, argv) -> None:
    if argv[0] == "sweep":
        argv += ["--storage", str(tmp_path / "j.log")]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and f"directory '{READ_ONLY}' is not writable" in err, err
    assert not (tmp_path / "j.log").exists()


def test_an_exported_run_file_is_written_whole(tmp_path, capsys) -> None:
    best = tmp_path / "best.yaml"
    argv = ["sweep", "--agent", "lqr", "--trials", "2", "--storage", str(tmp_path / "j.log"),
            "--tensorboard", "none", "--export-best", str(best)]  # fmt: skip
    assert main(argv) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best.yaml", "j.log"]  # no temp file

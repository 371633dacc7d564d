import os

import pytest

from mhi_mujoco.core.errors import OutputError
from mhi_mujoco.outputs.files import json_writer, prepare_folder, write_all


def test_write_all_writes_every_file_with_the_umask_mode(tmp_path):
    write_all(
        {
            tmp_path / "a.json": json_writer({"x": 1}),
            tmp_path / "b.txt": lambda p: p.write_text("b"),
        }
    )
    assert (tmp_path / "a.json").read_text() == '{\n  "x": 1\n}\n'
    umask = os.umask(0o022)
    os.umask(umask)
    assert (tmp_path / "b.txt").stat().st_mode & 0o777 == 0o666 & ~umask


def test_a_failing_writer_leaves_no_new_file_and_keeps_the_old_ones(tmp_path):
    (tmp_path / "a.json").write_text("old")

    def broken(path):
        path.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        write_all({tmp_path / "a.json": json_writer({"new": 1}), tmp_path / "b.txt": broken})
    assert (tmp_path / "a.json").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def test_nan_is_refused_in_json(tmp_path):
    with pytest.raises(ValueError):
        write_all({tmp_path / "a.json": json_writer({"x": float("nan")})})
    assert not list(tmp_path.iterdir())


def test_prepare_folder_refuses_to_replace_results(tmp_path):
    (tmp_path / "summary.json").write_text("{}")
    with pytest.raises(OutputError, match=r"already holds summary\.json"):
        prepare_folder(tmp_path, ("summary.json", "run.rrd"), force=False)
    assert prepare_folder(tmp_path, ("summary.json",), force=True) is False
    assert prepare_folder(tmp_path / "new", ("summary.json",), force=False) is True

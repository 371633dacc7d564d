"""``outputs.checkpoint``: the one all-or-none writer of every study, with its chunks.

The sweep, the experiment and a plug-in's study all run in :func:`all_or_none`; each
behaviour below is the one writer's, so it holds for every study alike."""

import pytest

from mhi_mujoco.core.errors import OutputError
from mhi_mujoco.outputs.checkpoint import (
    PARTIAL,
    all_or_none,
    keep_chunk,
    kept_chunk,
    write_chunk,
)
from mhi_mujoco.outputs.files import write_all

IDENTITY = {"study": "tiny", "chunk_trials": 2}


def _text(text: str):
    def write(path):
        path.write_text(text, encoding="utf-8")

    return write


def test_a_run_writes_its_files_and_its_checkpoint_goes(tmp_path):
    out = tmp_path / "out"
    with all_or_none(out, ["a.txt"], identity=IDENTITY, kind="tiny") as checkpoint:
        assert checkpoint == out / PARTIAL
        assert (checkpoint / "tiny.json").is_file()  # what the chunks belong to
        keep_chunk(checkpoint, 0, [0, 1], {"value": 1.5})
        write_all({out / "a.txt": _text("done")}, folder=out)
    assert (out / "a.txt").read_text() == "done"
    assert not (out / PARTIAL).exists()


def test_a_failed_run_keeps_its_finished_chunks_and_writes_no_result(tmp_path):
    out = tmp_path / "out"
    with (
        pytest.raises(KeyboardInterrupt),
        all_or_none(out, ["a.txt"], identity=IDENTITY, kind="tiny") as checkpoint,
    ):
        keep_chunk(checkpoint, 0, [0, 1], {"value": 1.5})
        raise KeyboardInterrupt
    assert sorted(p.name for p in (out / PARTIAL).iterdir()) == ["chunk_00000.npz", "tiny.json"]
    assert not (out / "a.txt").exists()


def test_a_run_failing_before_its_first_chunk_leaves_no_partial_and_no_empty_folder(tmp_path):
    out = tmp_path / "out"
    with (
        pytest.raises(RuntimeError),
        all_or_none(out, ["a.txt"], identity=IDENTITY, kind="tiny"),
    ):
        raise RuntimeError("boom")
    assert not out.exists()  # nothing to resume, and the folder it made is gone


def test_a_failed_run_leaves_what_the_folder_held(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("earlier")
    (out / "notes.md").write_text("mine")
    with (
        pytest.raises(RuntimeError),
        all_or_none(out, ["a.txt"], force=True, identity=IDENTITY, kind="tiny"),
    ):
        raise RuntimeError("boom")
    assert (out / "a.txt").read_text() == "earlier"
    assert (out / "notes.md").read_text() == "mine"
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "notes.md"]


def test_results_already_there_are_refused_before_any_work(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("earlier")
    with (
        pytest.raises(OutputError, match=r"already holds a.txt; .* --force"),
        all_or_none(out, ["a.txt"], identity=IDENTITY, kind="tiny"),
    ):
        pytest.fail("the body ran")


def _interrupted(out):
    with (
        pytest.raises(KeyboardInterrupt),
        all_or_none(out, ["a.txt"], identity=IDENTITY, kind="tiny") as checkpoint,
    ):
        keep_chunk(checkpoint, 0, [0, 1], {"value": 1.5})
        raise KeyboardInterrupt


def test_an_interrupted_run_is_refused_without_resume_or_force(tmp_path):
    out = tmp_path / "out"
    _interrupted(out)
    with (
        pytest.raises(OutputError, match="holds an interrupted run; pass --resume"),
        all_or_none(out, ["a.txt"], identity=IDENTITY, kind="tiny"),
    ):
        pytest.fail("the body ran")
    assert (out / PARTIAL / "chunk_00000.npz").is_file()  # the refusal kept it


def test_resume_continues_from_the_kept_chunks(tmp_path):
    out = tmp_path / "out"
    _interrupted(out)
    with all_or_none(out, ["a.txt"], resume=True, identity=IDENTITY, kind="tiny") as checkpoint:
        data, arrays = kept_chunk(checkpoint, 0, [0, 1])
        assert data == {"value": 1.5, "trials": [0, 1]} and arrays == {}
        assert kept_chunk(checkpoint, 1, [2, 3]) is None  # not finished: to run
        write_all({out / "a.txt": _text("done")}, folder=out)
    assert not (out / PARTIAL).exists()


def test_resume_refuses_another_configuration_and_keeps_its_chunks(tmp_path):
    out = tmp_path / "out"
    _interrupted(out)
    other = {**IDENTITY, "chunk_trials": 3}
    with (
        pytest.raises(OutputError, match="made with another tiny configuration"),
        all_or_none(out, ["a.txt"], resume=True, identity=other, kind="tiny"),
    ):
        pytest.fail("the body ran")
    assert (out / PARTIAL / "chunk_00000.npz").is_file()


def test_resume_refuses_a_chunk_of_other_trials(tmp_path):
    out = tmp_path / "out"
    _interrupted(out)
    with (
        pytest.raises(OutputError, match="holds a chunk 0 of other trials; pass --force"),
        all_or_none(out, ["a.txt"], resume=True, identity=IDENTITY, kind="tiny") as kept,
    ):
        kept_chunk(kept, 0, [0, 1, 2])
    assert (out / PARTIAL / "chunk_00000.npz").is_file()  # still there to resume


def test_resume_takes_a_chunk_an_earlier_version_kept_without_its_trial_ids(tmp_path):
    out = tmp_path / "out"
    _interrupted(out)
    write_chunk(out / PARTIAL, 0, {"value": 1.5})  # an experiment's chunk before the ids
    with all_or_none(out, ["a.txt"], resume=True, identity=IDENTITY, kind="tiny") as kept:
        data, _ = kept_chunk(kept, 0, [0, 1])
        assert data == {"value": 1.5}
        write_all({out / "a.txt": _text("done")}, folder=out)


def test_resume_without_an_interrupted_run_is_refused(tmp_path):
    with (
        pytest.raises(OutputError, match="holds no interrupted run to continue"),
        all_or_none(tmp_path, ["a.txt"], resume=True, identity=IDENTITY, kind="tiny"),
    ):
        pytest.fail("the body ran")


def test_force_starts_an_interrupted_run_over(tmp_path):
    out = tmp_path / "out"
    _interrupted(out)
    with all_or_none(out, ["a.txt"], force=True, identity=IDENTITY, kind="tiny") as checkpoint:
        assert kept_chunk(checkpoint, 0, [0, 1]) is None  # the old chunks are gone
        write_all({out / "a.txt": _text("done")}, folder=out)
    assert (out / "a.txt").read_text() == "done"


def test_a_run_without_chunks_keeps_no_checkpoint(tmp_path):
    out = tmp_path / "out"
    with all_or_none(out, ["a.txt"]) as checkpoint:
        assert checkpoint is None and not (out / PARTIAL).exists()
        write_all({out / "a.txt": _text("done")}, folder=out)
    assert sorted(p.name for p in out.iterdir()) == [".mhi-mujoco-files.json", "a.txt"]

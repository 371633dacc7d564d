"""A long command says how long it will take: one overall bar of its trials (elapsed,
time left), what ``--resume`` found and what is left, and times that add up."""

import re
import sys
from pathlib import Path

from small_panel import PAPER_PROTOCOL, SMALL_PANEL

from mhi_mujoco.cli import main
from mhi_mujoco.outputs.progress import SessionTimes, overall, resume_line

# The session's last line: "simulated 12 trials in 0.4 s (24 more from the checkpoint),
# analysed and wrote the results in 1.7 s, 2.2 s in all".
TIMES = re.compile(
    r"(?:simulated (\d+) trials|took all (\d+) trials from the checkpoint) in ([\d.]+) s"
    r"(?: \((\d+) more from the checkpoint\))?, analysed and wrote the results in "
    r"([\d.]+) s, ([\d.]+) s in all"
)


def _experiment(out: Path, *extra: str) -> list[str]:
    args = ["experiment", PAPER_PROTOCOL, "--out", str(out), "--set", "protocol.chunk_trials=12"]
    for override in SMALL_PANEL:
        args += ["--set", override]
    return [*args, *extra]


def _times(printed: str) -> tuple[int, int, int, int, int]:
    """The last line's (simulated now, from the checkpoint), then its times in tenths of
    a second (simulating, writing, in all)."""
    found = TIMES.search(printed)
    assert found, printed
    now, all_kept, simulate, kept, write, total = found.groups()
    resumed = int(all_kept or kept or 0)
    tenths = [round(float(t) * 10) for t in (simulate, write, total)]
    return int(now or 0), resumed, *tenths


def _interrupted_at_chunk(monkeypatch, number: int):
    """Make the experiment's ``number``-th chunk (from 1) raise KeyboardInterrupt."""
    import mhi_mujoco.studies.experiment.protocol as experiment

    original, calls = experiment._run_chunk, []

    def interrupt(*args, **kwargs):
        calls.append(1)
        if len(calls) == number:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    monkeypatch.setattr(experiment, "_run_chunk", interrupt)


def _interrupted_at_summary(monkeypatch):
    """Make the experiment stop once every chunk is kept, before its results."""
    import mhi_mujoco.studies.experiment.report as report

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "summarize_experiment", interrupted)


def test_an_experiment_shows_one_overall_bar_of_its_trials_on_a_terminal(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # as on a terminal
    _interrupted_at_summary(monkeypatch)  # the simulation only
    assert main(_experiment(tmp_path / "exp")) == 130
    err = capsys.readouterr().err
    # The overall bar, named after the experiment, counts its 36 trials (tqdm's
    # "n/total [elapsed<left, rate]"); the chunks' tick bars are lines of their own.
    assert re.search(r"paper_table2: +0%\|.*\| 0/36 \[00:00<\?", err)
    assert "trial/s]" in err and "tick" in err
    assert "trials simulated" not in err  # the plain lines are for logs


def test_a_resumed_experiment_says_what_it_found_and_its_times_add_up(
    tmp_path, monkeypatch, capsys
):
    out = tmp_path / "exp"
    _interrupted_at_chunk(monkeypatch, 3)  # two chunks of 12 trials kept
    assert main(_experiment(out)) == 130
    monkeypatch.undo()
    # Without a terminal, a line per tenth with the time elapsed and the time left.
    err = capsys.readouterr().err
    assert "%|" not in err  # no bar
    assert re.search(r"  12 of 36 trials simulated \([\d.]+ s, about [\d.]+ s left\)", err)
    assert main(_experiment(out, "--resume")) == 0
    captured = capsys.readouterr()
    line = f"resuming {out}: 24 of 36 trials done (2 chunks from the checkpoint), 12 left"
    assert captured.err.splitlines()[0] == line  # before anything runs
    assert re.search(r"  36 of 36 trials simulated \([\d.]+ s\)", captured.err)
    now, resumed, simulate, write, total = _times(captured.out)
    assert (now, resumed) == (12, 24)
    assert simulate <= total and write <= total and simulate + write <= total


def test_a_resumed_experiment_with_nothing_left_says_so(tmp_path, monkeypatch, capsys):
    out = tmp_path / "exp"
    _interrupted_at_summary(monkeypatch)  # every chunk kept
    assert main(_experiment(out)) == 130
    monkeypatch.undo()
    capsys.readouterr()
    assert main(_experiment(out, "--resume")) == 0
    captured = capsys.readouterr()
    assert captured.err.splitlines()[0] == (
        f"resuming {out}: all 36 trials done (3 chunks from the checkpoint), nothing left "
        "to simulate; analysing and writing the results"
    )
    assert "took all 36 trials from the checkpoint" in captured.out
    now, resumed, simulate, write, total = _times(captured.out)
    assert (now, resumed) == (0, 36) and simulate + write <= total


TINY_SWEEP = """
base = "wall_slide"
seeds = [3]
[set]
duration_s = 0.3
"wall.distance_m" = 0.002
"operator.press_speed_m_per_s" = 0.05
[grid]
"wall.stiffness_n_per_mm" = [0.4, 0.8]
"estimator.name" = ["raw", "smoother"]
"""


def test_a_resumed_sweep_says_what_it_found_and_its_times_add_up(tmp_path, monkeypatch, capsys):
    import mhi_mujoco.studies.sweep.report as report

    path = tmp_path / "tiny.toml"
    path.write_text(TINY_SWEEP, encoding="utf-8")
    out = tmp_path / "sweep"
    args = ["sweep", str(path), "--out", str(out), "--chunk-trials", "2"]
    original, calls = report.keep_chunk, []

    def interrupt_after_the_first_chunk(*args):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        original(*args)

    monkeypatch.setattr(report, "keep_chunk", interrupt_after_the_first_chunk)
    assert main(args) == 130
    monkeypatch.undo()
    capsys.readouterr()
    assert main([*args, "--resume"]) == 0
    captured = capsys.readouterr()
    line = f"resuming {out}: 2 of 4 trials done (1 chunk from the checkpoint), 2 left"
    assert line in captured.err.splitlines()
    now, resumed, simulate, write, total = _times(captured.out)
    assert (now, resumed) == (2, 2) and simulate + write <= total


def test_the_printed_parts_never_add_up_to_more_than_the_total():
    # Rounded to the nearest tenth, 0.06 + 0.06 would print as 0.1 + 0.1 of a 0.1 s total.
    for simulate, write in [(0.06, 0.06), (1.25, 2.35), (88.04, 1.26), (0.0, 0.0)]:
        times = SessionTimes(simulated=3, resumed=1, simulate_s=simulate, write_s=write)
        _, _, shown_simulate, shown_write, shown_total = _times(times.line(simulate + write))
        assert shown_simulate + shown_write <= shown_total


def test_the_resume_line_says_what_is_left():
    assert resume_line(Path("out"), 24, 60, 4) == (
        "resuming out: 24 of 60 trials done (4 chunks from the checkpoint), 36 left"
    )
    assert resume_line(Path("out"), 10, 40, 1, at_most=True).endswith(
        "(1 chunk from the checkpoint), at most 30 left"
    )


def test_the_bar_starts_at_the_checkpoint_and_counts_only_what_runs_now(capsys):
    times = SessionTimes()
    with overall(10, "demo", done=4, progress=True, times=times) as bar:
        count = bar.counter()
        count(2)  # a part of the work whose own count starts at 0
        count(3)
        bar.advance(2)
    assert (bar.done, bar.advanced, times.simulated, times.resumed) == (9, 5, 5, 4)
    assert "4/10" in capsys.readouterr().err

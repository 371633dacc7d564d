"""How a long command says where it stands: one overall bar of the trials done out of the
total (elapsed, time left), the line a resumed run starts with, and the times it ends with.

``overall`` is the bar: a tqdm bar on stderr where progress is shown (stderr a terminal,
unless the caller says otherwise), else a plain line per tenth, with the time elapsed and
the time left (for logs). A run resumed from a checkpoint starts the bar at the trials
the checkpoint holds, so that its rate and time left count only what runs now.
``resume_line`` is what ``--resume`` found and what is left; ``SessionTimes`` adds up the
parts of one session (simulated now, taken from the checkpoint, written) for the last line.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any


def shown(progress: bool | None = None) -> bool:
    """Whether progress bars are shown: ``progress`` where given, else whether stderr is a
    terminal."""
    return sys.stderr.isatty() if progress is None else progress


def seconds(value: float) -> str:
    """A duration for the console, rounded down to a tenth of a second, so that printed
    parts never add up to more than their printed total."""
    return f"{math.floor(max(value, 0.0) * 10) / 10:.1f}"


@dataclasses.dataclass
class SessionTimes:
    """What one session of a long command did, for its last line: the trials simulated
    now and those taken from a checkpoint, the time simulating and the time analysing and
    writing the results [s]. Filled by the runner (``overall(times=...)``, ``writing``)."""

    simulated: int = 0
    resumed: int = 0
    simulate_s: float = 0.0
    write_s: float = 0.0

    def simulating(self) -> contextlib.AbstractContextManager[None]:
        """Time the simulation (the trials' counts come from ``overall(times=...)``)."""
        return self._timed("simulate_s")

    def writing(self) -> contextlib.AbstractContextManager[None]:
        """Time the analysis and the writing of the results."""
        return self._timed("write_s")

    @contextlib.contextmanager
    def _timed(self, field: str) -> Iterator[None]:
        """Add the wall time of the body to ``field`` [s]."""
        started = time.perf_counter()
        try:
            yield
        finally:
            setattr(self, field, getattr(self, field) + time.perf_counter() - started)

    def line(self, total_s: float, unit: str = "trial") -> str:
        """``simulated 36 trials in 88.0 s (24 more from the checkpoint), analysed and wrote
        the results in 1.2 s, 89.5 s in all``: ``total_s`` is the whole session's, which
        holds both parts (and the setting up)."""
        if self.simulated or not self.resumed:
            head = f"simulated {_count(self.simulated, unit)} in {seconds(self.simulate_s)} s"
            if self.resumed:
                head += f" ({self.resumed} more from the checkpoint)"
        else:
            head = (
                f"took all {_count(self.resumed, unit)} from the checkpoint "
                f"in {seconds(self.simulate_s)} s"
            )
        return (
            f"{head}, analysed and wrote the results in {seconds(self.write_s)} s, "
            f"{seconds(max(total_s, self.simulate_s + self.write_s))} s in all"
        )


def _count(n: int, unit: str) -> str:
    return f"{n} {unit}" + ("" if n == 1 else "s")


def resume_line(out: Path, done: int, total: int, chunks: int, at_most: bool = False) -> str:
    """What ``--resume`` found in ``out`` and what is left: ``resuming out/x: 24 of 60 trials
    done (4 chunks from the checkpoint), 36 left``; ``at_most``: ``total`` is a bound (an
    adaptive design stops when it has its answer)."""
    found = f"{_count(chunks, 'chunk')} from the checkpoint"
    if done >= total:
        return (
            f"resuming {out}: all {total} trials done ({found}), nothing left to simulate; "
            "analysing and writing the results"
        )
    left = ("at most " if at_most else "") + f"{total - done} left"
    return f"resuming {out}: {done} of {total} trials done ({found}), {left}"


def say_resuming(out: Path, done: int, total: int, chunks: int, at_most: bool = False) -> None:
    """:func:`resume_line` on stderr."""
    print(resume_line(out, done, total, chunks, at_most), file=sys.stderr, flush=True)


class Progress:
    """The overall bar of :func:`overall`: ``advance(n)`` when n more are done,
    ``counter()`` for a callback given the count so far, ``aside()`` around a callback
    that prints its own line."""

    def __init__(self, total: int, label: str, done: int, unit: str, verb: str, bar: Any):
        self.total, self.label, self.unit, self.verb = total, label, unit, verb
        self.resumed = self.done = done
        self._bar = bar
        self.started = time.perf_counter()
        self._tenth = done * 10 // max(total, 1)

    @property
    def advanced(self) -> int:
        """How many were done since the bar started (not taken from a checkpoint)."""
        return self.done - self.resumed

    def advance(self, n: int = 1) -> None:
        """``n`` more done."""
        if n <= 0:
            return
        self.done += n
        if self._bar is not None:
            self._bar.update(n)
        elif self.verb:
            self._line()

    def counter(self) -> Callable[[int, int], None]:
        """A callback taking (done so far, in all) of one part of the work (a simulation
        of a study, whose own count starts at 0), advancing the bar by the difference."""
        last = [0]

        def count(so_far: int, _total: int = 0) -> None:
            self.advance(so_far - last[0])
            last[0] = max(last[0], so_far)

        return count

    def _line(self) -> None:
        """Without a bar, a line per tenth of the total: the count, elapsed and time left."""
        tenth = self.done * 10 // max(self.total, 1)
        if tenth <= self._tenth and self.done < self.total:
            return
        self._tenth = tenth
        elapsed = time.perf_counter() - self.started
        left = ""
        if self.advanced and self.done < self.total:
            left = f", about {seconds(elapsed / self.advanced * (self.total - self.done))} s left"
        print(
            f"  {self.done} of {self.total} {self.unit}s {self.verb} ({seconds(elapsed)} s{left})",
            file=sys.stderr,
            flush=True,
        )

    @contextlib.contextmanager
    def aside(self) -> Iterator[None]:
        """A block that prints to stderr itself (a callback's line): the bar is cleared
        before it and drawn again after it."""
        if self._bar is None:
            yield
            return
        with self._bar.external_write_mode(file=sys.stderr):
            yield

    def close(self) -> None:
        """Take the bar off the terminal."""
        if self._bar is not None:
            self._bar.close()


@contextlib.contextmanager
def overall(
    total: int,
    label: str,
    *,
    done: int = 0,
    unit: str = "trial",
    verb: str = "simulated",
    progress: bool | None = None,
    times: SessionTimes | None = None,
) -> Iterator[Progress]:
    """One overall bar of ``unit``s done out of ``total`` for the work inside the block.

    Args:
      total: how many in all (the trials of the run).
      label: the bar's name (the experiment's, the sweep's).
      done: how many are done already (from a checkpoint): the bar starts there.
      unit: what is counted (``trial``, ``case``, ``panel``).
      verb: the plain lines' verb where no bar is shown (``simulated``; "" for none).
      progress: show the bar (None: where stderr is a terminal); else a line per tenth.
      times: a session's times, given the counts done in the block and taken from the
        checkpoint.
    """
    bar = None
    if shown(progress):
        from tqdm import tqdm

        bar = tqdm(total=total, initial=done, desc=label, unit=unit, leave=False, file=sys.stderr)
    state = Progress(total, label, done, unit, verb, bar)
    try:
        yield state
    finally:
        state.close()
        if times is not None:
            times.simulated += state.advanced
            times.resumed += state.resumed

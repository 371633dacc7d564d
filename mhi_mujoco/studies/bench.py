"""``mhi-mujoco bench``: how close the closed loop stays to MuJoCo's own speed.

For the ``wall_slide`` model it measures, in one run on the user's machine:

- per case (nsim × nthread × duration), in a fresh process of its own so that each peak
  memory is its own: the first call's cost of the compiled kernels (``warmup_s``: loading
  them from their cache, or compiling them after an install), then the full closed loop
  (sensing, estimator, controllers, operator, and the reduction to metrics) on the tick
  it takes (``tick``: the compiled one, :mod:`mhi_mujoco.loop.compiled`, or the Python
  one and why) against the bare-physics floor, and their ratio. The floor is the
  physics of the closed loop's own motion: a twin batch of the same trials stepped
  tick by tick through the controls the loop applied (recorded by an untimed run
  first, ``ClosedLoop.run_controls``), with nothing else computed
  (``ClosedLoop.run_floor``). The two take turns of :data:`TURN_TICKS` ticks, so that
  both are timed in the same stretch of a shared machine's load (on a busy 2-core
  machine, 256 trials on 2 threads: 0.79 to 1.20 over 4 pairs timed one after the
  other, 1.08 to 1.10 over 3 runs in turns). Also: the floor at rest
  (``frozen_floor_s``, frozen controls: the hand held where it starts, the platform
  still; its solver has less to do than in motion, and it is timed alone), the same
  batch on the Python tick, the reference, in turns with the floor again
  (``python_ratio``), and the process's peak resident memory after the untimed run
  (less the bench's own record of the controls; the twin batch comes after);
- a single trial's real-time factor with and without the Rerun recording.

With ``repeat`` N, every case runs N times (each in a fresh process) and the report
gives the median of each time and ratio with their spread (lowest and highest): a shared
machine is noisy, and a single run can even show a closed loop "faster" than its floor.
A load average above the machine's cores before the run (other work sharing the machine)
is reported as a warning. ``ratio`` is then the median of the runs' ratios, which is not in
general the ratio of the median times. It reports; it does not pass or fail.
"""

from __future__ import annotations

import dataclasses
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from mhi_mujoco.core.versions import versions
from mhi_mujoco.outputs.progress import overall

BENCH_SCENARIO = "wall_slide"

# The closed loop and its floor take turns of this many ticks (see ``_in_turns``): short
# against the bursts of other work on a shared machine, long against the caches each
# turn leaves to the other.
TURN_TICKS = 50


@dataclasses.dataclass(frozen=True, kw_only=True)
class BenchCfg:
    """Sizes of a benchmark run.

    Attributes:
      sizes: batch sizes nsim.
      threads: batch thread counts (0: all cores).
      durations_s: simulated time of each case [s].
      scenario: scenario whose model and settings are benchmarked.
      repeat: runs of every case (and of the real-time factors); medians are reported.
    """

    sizes: tuple[int, ...] = (1, 16, 256, 1200)
    threads: tuple[int, ...] = (1, 0)
    durations_s: tuple[float, ...] = (2.0,)
    scenario: str = BENCH_SCENARIO
    repeat: int = 1

    def __post_init__(self) -> None:
        if not 1 <= self.repeat <= 100:
            raise ValueError(f"repeat = {self.repeat}: must be in [1, 100]")


def _peak_rss_mb() -> float:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 1024.0 if sys.platform != "darwin" else peak / 2**20


def run_case(scenario_name: str, nsim: int, nthread: int, duration_s: float) -> dict[str, Any]:
    """One case, in this process: the closed loop against its floor, timed in turns."""
    from mhi_mujoco.loop.engine import build_loop
    from mhi_mujoco.loop.scenario import load_scenario

    # The compiled kernels load (or, after an install, compile) on their first call in a
    # process: a one-off cost, timed apart on 10 ms runs of one and of two trials (their
    # arrays are laid out differently, and each layout is a kernel of its own).
    started = time.perf_counter()
    short = load_scenario(scenario_name, ["duration_s=0.01"])
    for count in (1, 2):
        warm = [dataclasses.replace(short, seed=i) for i in range(count)]
        for mode in ("auto", "python"):
            build_loop(warm, nthread=1, tick=mode).run(keep=(), metrics=True)
    warmup_s = time.perf_counter() - started
    base = load_scenario(scenario_name, [f"duration_s={duration_s}"])
    scenarios = [dataclasses.replace(base, seed=i) for i in range(nsim)]
    loop = build_loop(scenarios, nthread=nthread, tick="auto")  # whatever the environment
    # Untimed: a run as the timed ones (its memory is the case's), and what the floor
    # replays (the tape, left out of the memory).
    controls = loop.run_controls(metrics=True)
    peak_rss_mb = _peak_rss_mb() - controls.nbytes / 2**20
    twin = build_loop(scenarios, nthread=nthread, tick="python")  # the floor's own batch
    closed_s, floor_s = _in_turns(loop, twin, controls)
    tick = loop.tick_used  # the compiled tick, or the Python one and why
    frozen_floor_s = twin.run_floor()
    loop.tick_mode = "python"  # the reference, on the same batch against the same floor
    python_s, python_floor_s = _in_turns(loop, twin, controls)
    return {
        "nsim": nsim,
        "nthread": nthread or os.cpu_count(),
        "duration_s": duration_s,
        "floor_s": floor_s,
        "closed_loop_s": closed_s,
        "ratio": closed_s / floor_s,
        "frozen_floor_s": frozen_floor_s,
        "frozen_ratio": closed_s / frozen_floor_s,
        "turn_ticks": TURN_TICKS,
        "peak_rss_mb": peak_rss_mb,
        "warmup_s": warmup_s,
        "tick": tick,
        "python_closed_loop_s": python_s,
        "python_ratio": python_s / python_floor_s,
    }


def _in_turns(loop: Any, twin: Any, controls: Any) -> tuple[float, float]:
    """The closed loop's wall time [s] (its reset and its metrics' reduction included)
    and its floor's: ``twin``, a batch of the same trials, replays ``controls`` (the
    loop's own) for the :data:`TURN_TICKS` ticks of each chunk the loop has just run, so
    both are timed in the same stretch of the machine's load."""
    floor_steps = twin.floor_steps(controls)
    floor, aside = [], []

    def turn(start: int, chunk: Any) -> None:
        began = time.perf_counter()
        floor.append(floor_steps(start, start + len(chunk.time_s)))
        aside.append(time.perf_counter() - began)

    started = time.perf_counter()
    loop.run(keep=(), metrics=True, chunk_ticks=TURN_TICKS, on_chunk=turn)
    return time.perf_counter() - started - sum(aside), sum(floor)


def _case_in_child(scenario: str, nsim: int, nthread: int, duration_s: float) -> dict[str, Any]:
    command = [
        sys.executable,
        "-m",
        "mhi_mujoco.studies.bench",
        scenario,
        str(nsim),
        str(nthread),
        repr(duration_s),
    ]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        tail = (result.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"bench case nsim={nsim} nthread={nthread} failed: {tail}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def repeated_case(scenario: str, nsim: int, nthread: int, duration_s: float, repeat: int):
    """A case run ``repeat`` times, each in a fresh process: the medians of its times and
    ratio (``floor_s``, ``closed_loop_s``, ``ratio``), each run's ratio (``ratios``), the
    spread (``ratio_min``, ``ratio_max``) and the largest peak memory."""
    runs = [_case_in_child(scenario, nsim, nthread, duration_s) for _ in range(repeat)]
    ratios = [r["ratio"] for r in runs]
    frozen = [r["frozen_ratio"] for r in runs]
    return {
        "nsim": nsim,
        "nthread": runs[0]["nthread"],
        "duration_s": duration_s,
        "floor_s": statistics.median(r["floor_s"] for r in runs),
        "closed_loop_s": statistics.median(r["closed_loop_s"] for r in runs),
        "ratio": statistics.median(ratios),
        "ratio_min": min(ratios),
        "ratio_max": max(ratios),
        "ratios": ratios,
        "frozen_floor_s": statistics.median(r["frozen_floor_s"] for r in runs),
        "frozen_ratio": statistics.median(frozen),
        "frozen_ratio_min": min(frozen),
        "frozen_ratio_max": max(frozen),
        "turn_ticks": runs[0]["turn_ticks"],
        "repeat": repeat,
        "peak_rss_mb": max(r["peak_rss_mb"] for r in runs),
        "warmup_s": statistics.median(r["warmup_s"] for r in runs),
        "tick": runs[0]["tick"],
        "python_closed_loop_s": statistics.median(r["python_closed_loop_s"] for r in runs),
        "python_ratio": statistics.median(r["python_ratio"] for r in runs),
    }


def load_warning() -> str | None:
    """A line when the 1-minute load average exceeds the cores (the timings are then
    shared with other work), else None."""
    try:
        load = os.getloadavg()[0]
    except OSError:  # not available here
        return None
    cores = os.cpu_count() or 1
    if load <= cores:
        return None
    return (
        f"the load average ({load:.1f}) exceeds the {cores} cores: other work shares the "
        "machine, so these timings are slower and noisier than the code"
    )


def realtime_factors(scenario_name: str, repeat: int = 3) -> dict[str, float | list[float]]:
    """Single-trial real-time factor of the full scenario, with and without recording:
    the best of ``repeat`` runs of each, and the median of the paired overheads."""
    from mhi_mujoco.loop.engine import simulate
    from mhi_mujoco.loop.metrics import summarize
    from mhi_mujoco.loop.scenario import load_scenario
    from mhi_mujoco.outputs.recording import SceneCfg, write_recording

    scenario = load_scenario(scenario_name)
    scene = SceneCfg()
    bare, recorded = [], []
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(repeat):
            started = time.perf_counter()
            summarize(simulate([scenario], tick="auto"))
            bare.append(time.perf_counter() - started)
            started = time.perf_counter()
            trace = simulate([scenario], display_rate_hz=scene.display_rate_hz, tick="auto")
            summarize(trace)
            write_recording(trace, Path(folder) / "run.rrd", scene=scene)
            recorded.append(time.perf_counter() - started)
    best_bare, best_recorded = min(bare), min(recorded)
    overheads = [r / b - 1.0 for r, b in zip(recorded, bare, strict=True)]
    return {
        "duration_s": scenario.duration_s,
        "without_recording": scenario.duration_s / best_bare,
        "with_recording": scenario.duration_s / best_recorded,
        "recording_overhead": best_recorded / best_bare - 1.0,
        "recording_overhead_median": statistics.median(overheads),
        "recording_overhead_spread": [min(overheads), max(overheads)],
        "repeat": repeat,
    }


def machine() -> dict[str, Any]:
    """The machine and the versions a bench's numbers belong to."""
    return {
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": versions("rerun-sdk"),  # without importing Rerun here
    }


def run_bench(cfg: BenchCfg, progress=None) -> dict[str, Any]:
    """Every case in its own process, then the real-time factors here. ``progress``:
    called with a line per case (None: silent); with it, one overall bar of the cases
    where stderr is a terminal (``outputs.progress``)."""
    warnings = [w for w in (load_warning(),) if w]
    cases = []
    runs = [(d, t, n) for d in cfg.durations_s for t in cfg.threads for n in cfg.sizes]
    shown = None if progress is not None else False
    with overall(len(runs), "bench", unit="case", verb="", progress=shown) as bar:
        for duration, nthread, nsim in runs:
            if progress is not None:
                with bar.aside():
                    progress(
                        f"nsim {nsim:>5}, nthread {nthread or os.cpu_count()}, {duration:g} s"
                        + (f", {cfg.repeat} runs" if cfg.repeat > 1 else "")
                        + " ..."
                    )
            cases.append(repeated_case(cfg.scenario, nsim, nthread, duration, cfg.repeat))
            bar.advance()
    largest = max(cases, key=lambda c: (c["nsim"], c["duration_s"]))
    realtime = realtime_factors(cfg.scenario, max(cfg.repeat, 3))
    return {
        "scenario": cfg.scenario,
        "repeat": cfg.repeat,
        "cases": cases,
        "realtime_factor": realtime,
        "peak_rss_mb": largest["peak_rss_mb"],
        "peak_rss_case": {k: largest[k] for k in ("nsim", "nthread", "duration_s")},
        "machine": machine(),
        "warnings": warnings,
    }


def format_bench(report: dict[str, Any]) -> str:
    repeat = report.get("repeat", 1)
    median = " (medians)" if repeat > 1 else ""
    lines = [
        f"{'nsim':>6} {'nthread':>8} {'sim [s]':>8} {'floor [s]':>10} "
        f"{'closed loop [s]':>16} {'ratio':>7} {'spread':>12} {'at rest':>8} "
        f"{'Python tick':>12} {'peak RSS [MB]':>14}{median}"
    ]
    nan = float("nan")
    for c in report["cases"]:
        spread = f"{c['ratio_min']:.2f}-{c['ratio_max']:.2f}" if repeat > 1 else ""
        lines.append(
            f"{c['nsim']:>6} {c['nthread']:>8} {c['duration_s']:>8g} "
            f"{c['floor_s']:>10.3f} {c['closed_loop_s']:>16.3f} {c['ratio']:>7.2f} "
            f"{spread:>12} {c.get('frozen_ratio', nan):>8.2f} "
            f"{c.get('python_ratio', nan):>12.2f} {c['peak_rss_mb']:>14.0f}"
        )
    lines.append(
        "floor: the physics of the loop's own motion (its controls replayed), timed in "
        f"turns of {TURN_TICKS} ticks with the closed loop; 'at rest': the closed loop "
        "against the batch stepped with frozen controls, timed alone"
    )
    ticks = sorted({c["tick"] for c in report["cases"] if "tick" in c})
    if ticks:
        lines.append(
            "haptic tick: " + ", ".join(ticks) + "; 'Python tick': the reference tick's ratio "
            "on the same batch (mhi_mujoco.loop.compiled)"
        )
    warmups = [c["warmup_s"] for c in report["cases"] if "warmup_s" in c]
    if warmups:
        lines.append(
            f"first call of the compiled kernels in a fresh process (not in the times above): "
            f"{min(warmups):.2f}-{max(warmups):.2f} s"
        )
    rtf = report["realtime_factor"]
    lines.append(
        f"single trial of {report['scenario']} ({rtf['duration_s']:g} s): real-time "
        f"factor {rtf['without_recording']:.1f} without recording, "
        f"{rtf['with_recording']:.1f} with (+{100 * rtf['recording_overhead']:.0f}%; median "
        f"of {rtf['repeat']} paired runs +{100 * rtf['recording_overhead_median']:.0f}%)"
    )
    for warning in report.get("warnings", []):
        lines.append(f"warning: {warning}")
    m = report["machine"]
    lines.append(
        f"{m['cores']} cores, {m['platform']}, "
        + ", ".join(f"{k} {v}" for k, v in m["versions"].items())
    )
    return "\n".join(lines)


def _child_main(argv: list[str]) -> None:
    scenario, nsim, nthread, duration = argv
    print(json.dumps(run_case(scenario, int(nsim), int(nthread), float(duration))))


if __name__ == "__main__":
    _child_main(sys.argv[1:])

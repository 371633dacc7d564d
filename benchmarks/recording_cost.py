"""What the Rerun recording adds to a run of ``wall_slide``: a ratio, measured in one run.

    python benchmarks/recording_cost.py [--repeat 5] [--scenario wall_slide]

Times, for a single trial, (a) the simulation and its metrics alone and (b) the same
with the display-rate body poses recorded and the ``.rrd`` written, interleaved and
repeated; reports the medians and their ratio. A benchmark, not a test: it reports.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from mhi_mujoco.engine import simulate
from mhi_mujoco.metrics import summarize
from mhi_mujoco.recording import SceneCfg, write_recording
from mhi_mujoco.scenario import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="wall_slide")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    scene = SceneCfg()
    bare, recorded = [], []
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.rrd"
        for _ in range(args.repeat):
            started = time.perf_counter()
            summarize(simulate([scenario]))
            bare.append(time.perf_counter() - started)

            started = time.perf_counter()
            trace = simulate([scenario], display_rate_hz=scene.display_rate_hz)
            summarize(trace)
            write_recording(trace, path, scene=scene)
            recorded.append(time.perf_counter() - started)
        size_mb = path.stat().st_size / 1e6
    a, b = statistics.median(bare), statistics.median(recorded)
    print(f"{args.scenario}, {scenario.duration_s:g} s simulated, median of {args.repeat}:")
    print(f"  without recording  {a:.3f} s  (real-time factor {scenario.duration_s / a:.1f})")
    print(
        f"  with recording     {b:.3f} s  (real-time factor {scenario.duration_s / b:.1f}),"
        f" run.rrd {size_mb:.1f} MB"
    )
    print(f"  ratio              {b / a:.3f}  (the recording adds {100 * (b / a - 1):.0f}%)")


if __name__ == "__main__":
    main()

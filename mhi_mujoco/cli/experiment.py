"""``mhi-mujoco experiment``: a perceptual experiment (the paper's Table 2), with its
companion studies, run by the experiment's study (``cli.study``)."""

from __future__ import annotations

import argparse

from mhi_mujoco.cli.study import study_command


def experiment_command(args: argparse.Namespace) -> int:
    return study_command(
        "experiment",
        args,
        args.protocol,
        sensitivity=args.sensitivity,
        prior=args.prior,
        measure_floor=args.measure_floor,
    )

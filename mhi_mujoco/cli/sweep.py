"""``mhi-mujoco sweep``: a sweep file, or any other study's file (sensitivity, prior,
coverage, replication, a plug-in's), run by the study of its kind (``cli.study``)."""

from __future__ import annotations

import argparse

from mhi_mujoco.cli.study import study_command


def sweep_command(args: argparse.Namespace) -> int:
    from mhi_mujoco.core.files import kind_info, kind_of_file

    kind = kind_of_file(args.file)
    if kind_info(kind).command != "sweep":
        kind = "sweep"  # read as a sweep, it is refused in one line naming its command
    return study_command(kind, args, args.file)

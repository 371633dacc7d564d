"""Outputs: files written atomically, checkpoints, Rerun recordings, figures, the viewer
and the progress a long command shows."""

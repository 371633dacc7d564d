"""Outputs: files written atomically, checkpoints, Rerun recordings, figures and the viewer."""

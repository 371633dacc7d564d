"""A sweep: a scenario over a grid of its keys and seeds, its file, report and figure."""

"""Reading ``.rrd`` files back with Rerun's own reader, for the tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rerun.chunk import RrdReader


def read_series(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every scalar series of a recording: entity path → (sim_time [s], values)."""
    pieces: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "Scalars:scalars" not in names or "sim_time" not in names:
            continue
        time = batch.column(names.index("sim_time")).to_numpy().astype("timedelta64[ns]")
        values = batch.column(names.index("Scalars:scalars")).to_pylist()
        pieces.setdefault(chunk.entity_path, []).append(
            (time.astype(np.int64) * 1e-9, np.array([v[0] for v in values]))
        )
    series = {}
    for entity, parts in pieces.items():
        time = np.concatenate([p[0] for p in parts])
        values = np.concatenate([p[1] for p in parts])
        order = np.argsort(time, kind="stable")
        series[entity] = (time[order], values[order])
    return series


def read_static_text(path: Path) -> dict[str, str]:
    """Static text documents of a recording: entity path → text."""
    texts = {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if chunk.is_static and "TextDocument:text" in names:
            value = batch.column(names.index("TextDocument:text")).to_pylist()[0]
            texts[chunk.entity_path] = value[0] if isinstance(value, list) else value
    return texts


def read_columns(path: Path, entity: str) -> dict[str, list]:
    """Every component column of one entity (static and temporal rows), as Python lists."""
    columns: dict[str, list] = {}
    for chunk in RrdReader(path).stream():
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if ":" not in name:  # row ids and time columns
                continue
            columns.setdefault(name, []).extend(batch.column(name).to_pylist())
    return columns


def entity_paths(path: Path) -> set[str]:
    return {chunk.entity_path for chunk in RrdReader(path).stream()}

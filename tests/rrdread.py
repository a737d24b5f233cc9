"""Reading a saved .rrd back with Rerun's own reader (``rerun.chunk.RrdReader``), for the tests of
every recording the product writes: entities, timelines, component values and the blueprint."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Rrd:
    """One .rrd file: its recording's chunks by entity, and its blueprint's views."""

    chunks: dict[str, list] = field(default_factory=lambda: defaultdict(list))
    views: list[dict] = field(default_factory=list)
    blueprint_entities: set[str] = field(default_factory=set)
    time_panel_timeline: str | None = None

    @property
    def entities(self) -> set[str]:
        """Entity paths of the recording (leading slash)."""
        return set(self.chunks)

    def timelines(self, entity: str) -> set[str]:
        """Timelines of an entity's temporal chunks (``log_time``/``log_tick`` left out)."""
        return {t for c in self.chunks[entity] for t in c.timeline_names} - {"log_time", "log_tick"}

    def is_static(self, entity: str) -> bool:
        """True when every chunk of the entity is static."""
        return bool(self.chunks[entity]) and all(c.is_static for c in self.chunks[entity])

    def rows(self, entity: str, component: str, timeline: str) -> list[tuple[int, list]]:
        """(time on ``timeline``, value list) of every row holding ``component`` (e.g. ``Points3D:colors``),
        sorted by time; durations are nanoseconds."""
        out = []
        for c in self.chunks[entity]:
            b = c.to_record_batch()
            if component not in b.schema.names or timeline not in b.schema.names:
                continue
            times, values = _ints(b.column(timeline)), b.column(component).to_pylist()
            out += [(t, v) for t, v in zip(times, values, strict=True) if v is not None]
        return sorted(out, key=lambda r: r[0])

    def static_value(self, entity: str, component: str) -> list | None:
        """The static value of a component, or None."""
        for c in self.chunks[entity]:
            b = c.to_record_batch()
            if c.is_static and component in b.schema.names:
                return b.column(component).to_pylist()[-1]
        return None


def _ints(column) -> list[int]:
    """A time column as integers (nanoseconds for durations and timestamps, else the sequence)."""
    import pyarrow as pa

    if pa.types.is_duration(column.type) or pa.types.is_timestamp(column.type):
        column = column.cast(pa.int64())
    return column.to_pylist()


def rgba(packed: list[int]) -> np.ndarray:
    """Rerun's packed 0xRRGGBBAA colours as (N, 3) uint8 RGB."""
    p = np.asarray(packed, dtype=np.uint64)
    return np.stack([(p >> 24) & 255, (p >> 16) & 255, (p >> 8) & 255], axis=1).astype(np.uint8)


def read_rrd(path: str | Path) -> Rrd:
    """Read ``path``: the one recording's chunks and the blueprint's views (class, origin, name)."""
    import rerun as rr

    reader = rr.chunk.RrdReader(str(path))
    out = Rrd()
    recordings = reader.recordings()
    assert len(recordings) == 1, f"{path}: {len(recordings)} recordings"
    for c in reader.stream(store=recordings[0]).to_chunks():
        out.chunks[c.entity_path].append(c)
    for bp in reader.blueprints():
        for c in reader.stream(store=bp).to_chunks():
            out.blueprint_entities.add(c.entity_path)
            b = c.to_record_batch()
            names = b.schema.names
            if "ViewBlueprint:class_identifier" in names:
                out.views.append({
                    "class": b.column("ViewBlueprint:class_identifier").to_pylist()[-1][0],
                    "origin": (b.column("ViewBlueprint:space_origin").to_pylist()[-1] or [None])[0]
                    if "ViewBlueprint:space_origin" in names else None,
                    "name": (b.column("ViewBlueprint:display_name").to_pylist()[-1] or [None])[0]
                    if "ViewBlueprint:display_name" in names else None,
                })
            for n in names:
                if n.startswith("TimePanelBlueprint:timeline"):
                    out.time_panel_timeline = b.column(n).to_pylist()[-1][0]
    return out

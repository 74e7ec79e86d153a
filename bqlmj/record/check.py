"""What a viewer would draw wrong in a recording, read back with Rerun's own reader."""

from __future__ import annotations

from pathlib import Path

# Each batch's primary component: Rerun draws as many instances as it has entries, repeats a
# shorter component's last entry (clamping: one colour for all) and drops what a longer one has
# beyond (60 box centres with one size draw one box). Fields that are one per batch are left out.
PRIMARY = {
    "Boxes2D": "half_sizes", "Boxes3D": "half_sizes", "Ellipsoids3D": "half_sizes",
    "Points2D": "positions", "Points3D": "positions", "LineStrips2D": "strips", "LineStrips3D": "strips",
    "Arrows2D": "vectors", "Arrows3D": "vectors", "Capsules3D": "lengths", "Cylinders3D": "lengths",
}  # fmt: skip
PER_BATCH = {"draw_order", "fill_mode", "show_labels"}


def check_recording(path: str | Path) -> list[str]:
    """What a viewer would draw wrong in the recording at ``path``, read back with Rerun's own
    reader (a file saved by a stopped viewer, without a footer, reads too): every batch of boxes,
    points, lines, arrows and shapes with a per-instance component longer than its primary one
    (``PRIMARY``: Rerun draws that many and drops the rest; 60 box centres with one size is one box),
    and every view of the blueprint whose origin holds no data, and a file with no data at all (a
    header, an empty recording). Empty: nothing found."""
    import warnings

    from rerun.chunk import RrdReader

    problems, entities = [], set()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "RRD file has no footer"
        reader = RrdReader(str(path))
        for store in reader.recordings():
            for ch in reader.stream(store=store):
                entities.add(ch.entity_path)
                rb = ch.to_record_batch()
                names = rb.schema.names
                for batch in {n.split(":")[0] for n in names if ":" in n} & set(PRIMARY):
                    cols = [n for n in names if n.startswith(batch + ":") and n.split(":")[1] not in PER_BATCH]
                    values = {n.split(":")[1]: rb.column(n).to_pylist() for n in cols}
                    primary = values.get(PRIMARY[batch])
                    for i in range(rb.num_rows):
                        counts = {n: len(v[i]) for n, v in values.items() if v[i] is not None}
                        drawn = len(primary[i]) if primary is not None and primary[i] is not None else 0
                        if counts and max(counts.values()) > drawn:
                            problems.append(f"{ch.entity_path}: {batch} row {i} draws {drawn} of {counts}")
                            break
        for store in reader.blueprints():
            for ch in reader.stream(store=store):
                rb = ch.to_record_batch()
                if "ViewBlueprint:space_origin" not in rb.schema.names:
                    continue
                for origin in rb.column("ViewBlueprint:space_origin").to_pylist():
                    o = "/" + (origin[0] if origin else "").lstrip("/")
                    if not any(e == o or e.startswith(o.rstrip("/") + "/") for e in entities):
                        problems.append(f"the blueprint's view of {o} shows no data")
    if not {e for e in entities if not e.startswith("/__")}:  # /__properties and the like: Rerun's own
        problems.insert(0, f"{path} holds no recorded data (no entity of its own in any recording)")
    return problems

"""The project's own plain track CSV (what `c2ftp predict --input` reads and the embedded
sample uses): header ``vehicle_id,t_s,x_m,y_m`` + optional ``lane`` (ids ascending to the
right of travel), ``heading_rad`` (direction of travel, radians counter-clockwise from +x,
e.g. the lane direction from a map) and ``recording``. Metres and seconds in any planar
frame; without headings each target's frame comes from its own motion (docs/FRAMES.md)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .tracks import DataFormatError, TrackTable, check_monotonic



def read_track_csv(path: Path) -> TrackTable:
    """The runtime's reader (c2ftp_runtime.io.read_tracks_csv) as a TrackTable, with the
    readers' rule that time strictly increases within a vehicle in file order."""
    from c2ftp_runtime.errors import InputError
    from c2ftp_runtime.io import read_tracks_csv
    try:
        t = read_tracks_csv(path)
    except InputError as e:
        raise DataFormatError(str(e)) from None
    check_monotonic(Path(path), t.vehicle_id, t.t_s)
    return TrackTable(recording=t.recording, vehicle_id=t.vehicle_id, t_s=t.t_s, x_m=t.x_m, y_m=t.y_m,
                      lane=t.lane, heading_rad=t.heading_rad)


def write_track_csv(path: Path, t: TrackTable) -> None:
    from c2ftp.io import atomic_write_bytes
    head = t.heading_rad is not None
    lines = ["recording,vehicle_id,t_s,x_m,y_m,lane" + (",heading_rad" if head else "")]
    for i, (r, v, ts, x, y, ln) in enumerate(zip(t.recording, t.vehicle_id, t.t_s, t.x_m, t.y_m, t.lane)):
        lines.append(f"{r},{v},{ts:.1f},{x:.4f},{y:.4f},{ln}" + (f",{t.heading_rad[i]:.6f}" if head else ""))
    atomic_write_bytes(Path(path), ("\n".join(lines) + "\n").encode())

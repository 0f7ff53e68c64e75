#!/usr/bin/env python3
"""Bit-for-bit comparison of two run directories: every column of every table both hold
(crossings, flow, profiles, packing) compared as raw bits, and run.json's ``results``,
``steadiness``, ``phases`` (wall times left out) and ``particle_steps``.

    python3 scripts/compare_runs.py DIR_A DIR_B

Exit 0 when they agree, 1 (naming the first difference of each part) when not.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

TABLES = ("crossings", "flow", "profiles", "packing")


def _same_column(a, b) -> bool:
    """Equal nulls, and equal bits where not null (NaN = NaN when its bits are the same)."""
    if a.type != b.type or a.null_count != b.null_count:
        return False
    if not (a.is_null().to_pylist() == b.is_null().to_pylist()):
        return False
    if pa.types.is_floating(a.type):
        x = np.asarray(a.fill_null(0).to_numpy()).view(np.uint64)
        y = np.asarray(b.fill_null(0).to_numpy()).view(np.uint64)
        return bool(np.array_equal(x, y))
    return a.to_pylist() == b.to_pylist()


def _strip_wall(x):
    """Leaves out what depends on the machine's speed: wall times and rates per second."""
    if isinstance(x, dict):
        return {k: _strip_wall(v) for k, v in x.items() if "wall" not in k and not k.endswith("per_s")}
    if isinstance(x, list):
        return [_strip_wall(v) for v in x]
    return x


def main(a: str, b: str) -> int:
    da, db = Path(a), Path(b)
    bad = 0
    for name in TABLES:
        pa_, pb_ = da / f"{name}.parquet", db / f"{name}.parquet"
        if not pa_.is_file() and not pb_.is_file():
            continue
        if not (pa_.is_file() and pb_.is_file()):
            print(f"{name}: only in one of the two")
            bad += 1
            continue
        ta, tb = pq.read_table(pa_), pq.read_table(pb_)
        if ta.schema != tb.schema or ta.num_rows != tb.num_rows:
            print(f"{name}: schema or row count differ ({ta.num_rows} / {tb.num_rows} rows)")
            bad += 1
            continue
        same = all(_same_column(ta[c], tb[c]) for c in ta.column_names)
        print(f"{name}: {'identical' if same else 'DIFFERENT'} ({ta.num_rows} rows)")
        bad += not same
    ja, jb = json.loads((da / "run.json").read_text()), json.loads((db / "run.json").read_text())
    for key in ("results", "steadiness", "phases", "particle_steps", "simulated_time_s", "t_open_s", "sampling_window_s"):
        x, y = _strip_wall(ja.get(key)), _strip_wall(jb.get(key))
        same = json.dumps(x, sort_keys=True) == json.dumps(y, sort_keys=True)
        print(f"run.json {key}: {'identical' if same else 'DIFFERENT'}")
        bad += not same
    return 1 if bad else 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))

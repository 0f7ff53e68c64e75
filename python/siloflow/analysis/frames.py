"""Inputs of the analysis: tables as polars DataFrames (a pyarrow Table is converted), arrays,
and the direction of each crossing of the outlet plane."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any, Union

import numpy as np
import polars as pl
import pyarrow as pa

from siloflow._typing import Array

__all__ = ["ArrayLike", "Table", "crossing_directions"]

#: A table argument: a polars DataFrame or a pyarrow Table.
Table = Union[pl.DataFrame, pa.Table]
#: An array argument: a sequence of floats, a numpy array or a polars Series.
ArrayLike = Union[Sequence[float], Array, pl.Series]


def _frame(t: Any, name: str) -> pl.DataFrame:
    if isinstance(t, pl.DataFrame):
        return t
    if isinstance(t, (pa.Table, pa.RecordBatch)):
        out = pl.from_arrow(t)
        assert isinstance(out, pl.DataFrame)
        return out
    raise TypeError(f"{name}: expected a polars DataFrame or a pyarrow Table, got {type(t).__name__}")


def _require(df: pl.DataFrame, cols: Iterable[str], name: str) -> None:
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise ValueError(f"{name}: missing column(s) {missing} (has {df.columns})")


def crossing_directions(crossings: Table) -> Array:
    """The direction of each row of a crossings table as int64: +1 downward, −1 upward.

    From the ``direction`` column; a table without it (written before upward crossings were
    recorded) holds downward crossings only, so every row is +1. Any other value is a
    ValueError naming the row."""
    df = _frame(crossings, "crossings")
    if "direction" not in df.columns:
        return np.ones(df.height, dtype=np.int64)
    d = df["direction"].to_numpy().astype(np.int64)
    bad = np.flatnonzero((d != 1) & (d != -1))
    if bad.size:
        raise ValueError(
            f"crossings: direction[{bad[0]}] = {d[bad[0]]}: allowed +1 (down) or -1 (up)"
        )
    return d


def _arr(x: ArrayLike, name: str) -> Array:
    a = np.asarray(x.to_numpy() if isinstance(x, pl.Series) else x, dtype=float).ravel()
    return a


def _same_len(**arrays: Array) -> int:
    lens = {k: v.size for k, v in arrays.items()}
    if len(set(lens.values())) > 1:
        raise ValueError(f"arrays must have the same length, got {lens}")
    return next(iter(lens.values()))

"""The tidy export: every logged value of a game as one table (``time, community, variable, source,
value``, plus ``double`` for numbers) and the 10 Hz grid, as parquet and CSV.

Rows are the de-duplicated, time-sorted rows of every log on the game clock (s since the shoreside
LOGSTART), so one filter on ``variable`` gives a variable across all communities.
"""
import os
from typing import Dict

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from .game import RebuiltGame

COLUMNS = ("time", "community", "variable", "source", "value", "double")


def tidy(game: RebuiltGame) -> pd.DataFrame:
    """All rows of all logs, time-sorted (ties keep shoreside first)."""
    frames = []
    logs = ([game.shore] if game.shore is not None else []) + list(game.vehicles.values())
    for rows in logs:
        cols = rows.cols
        source_names = [s + (":" + a if a else "") for s, a in zip(
            np.array(cols.src_names, dtype=object)[cols.src], np.array(cols.aux_names, dtype=object)[cols.aux])]
        values = np.empty(len(cols), dtype=object)
        values[~cols.is_double] = list(cols.strings)
        values[cols.is_double] = [repr(v) for v in cols.double[cols.is_double].tolist()]
        frames.append(pd.DataFrame({
            "time": rows.time,
            "community": rows.log.community,
            "variable": pd.Categorical.from_codes(cols.var, categories=cols.var_names),
            "source": source_names,
            "value": values,
            "double": np.where(cols.is_double, cols.double, np.nan),
        }))
    if not frames:
        return pd.DataFrame({c: [] for c in COLUMNS})
    out = pd.concat(frames, ignore_index=True)
    for name in ("community", "variable", "source"):
        out[name] = out[name].astype(str).astype("category")
    return out.sort_values("time", kind="stable").reset_index(drop=True)


def write_table(frame: pd.DataFrame, stem: str) -> Dict[str, str]:
    """``stem.parquet`` and ``stem.csv``; returns the paths written."""
    folder = os.path.dirname(stem)
    if folder:
        os.makedirs(folder, exist_ok=True)
    parquet, csv = stem + ".parquet", stem + ".csv"
    table = pa.Table.from_pandas(frame, preserve_index=False)
    pq.write_table(table, parquet)
    # pyarrow's writer: ~10x pandas' to_csv on the 650 k-row export; categories as their text
    plain = table.cast(pa.schema([pa.field(f.name, f.type.value_type if pa.types.is_dictionary(f.type) else f.type)
                                  for f in table.schema]))
    pacsv.write_csv(plain, csv)
    return {"parquet": parquet, "csv": csv}

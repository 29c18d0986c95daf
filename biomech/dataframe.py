"""Results and tables as pandas DataFrames (pandas is the optional extra ``biomech[pandas]``).

A leaf module: it imports nothing of biomech but :mod:`biomech.errors`, and pandas only when a
DataFrame is asked for (pandas costs about 0.3 s to import, and the engine does not need it).
"""
from __future__ import annotations

import numpy as np

from biomech.errors import BiomechError


def to_dataframe(time, columns, data, units=None, name: str = ""):
    """A DataFrame of ``data`` (n, k) with a ``time`` index (s, n) and ``columns`` (k names);
    ``units`` (a str for every column, or {column: unit}) goes into ``df.attrs['units']``, and
    ``name`` into ``df.attrs['name']``."""
    try:
        import pandas as pd  # optional dependency, imported only here (see the module docstring)
    except ImportError:  # pragma: no cover - pandas is installed in the test environment
        raise BiomechError("to_pandas() needs pandas: pip install 'biomech[pandas]'") from None
    data = np.asarray(data)
    columns = list(columns)
    if data.shape != (len(time), len(columns)):
        raise BiomechError(f"to_pandas: data {data.shape} does not match {len(time)} times x {len(columns)} columns")
    df = pd.DataFrame(data, index=pd.Index(np.asarray(time, float), name="time"), columns=columns)
    if isinstance(units, str):
        units = {c: units for c in columns}
    df.attrs["units"] = dict(units or {})
    df.attrs["time_unit"] = "s"
    if name:
        df.attrs["name"] = name
    return df

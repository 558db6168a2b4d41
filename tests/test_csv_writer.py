"""The run folders' fast CSV writer, cell for cell against pandas."""

from __future__ import annotations

import numpy as np
import pytest


def test_plant_csv_text_is_byte_for_byte_what_pandas_writes():
    """The master's fast writer against pandas' to_csv, on awkward doubles
    (subnormal, huge, negative zero, 0.1 + 0.2, NaN), integers, booleans and
    held scalars: every cell reads back to the same value."""
    import io

    import pandas as pd

    from cosim.engine.folders import csv_text

    rng = np.random.default_rng(7)
    n = 64
    awkward = np.array([5e-324, 1.7976931348623157e308, -0.0, 0.1 + 0.2, np.nan, 1e16,
                        123456789.0, -1e-5])
    table = {"t": np.cumsum(rng.uniform(0.01, 10, n)), "k": 3,
             "x_B": np.concatenate([awkward, rng.normal(0, 1e3, n - len(awkward))]),
             "y": rng.lognormal(0, 20, n), "u": 0.30000000000000004, "on": True,
             "flag": rng.integers(0, 2, n), "b": rng.integers(0, 2, n).astype(bool)}
    frame = pd.DataFrame({k: (v if np.ndim(v) else [v] * n) for k, v in table.items()})
    for header in (True, False):
        assert csv_text(table, n, header) == frame.to_csv(index=False, header=header)
    back = pd.read_csv(io.StringIO(csv_text(table, n, True)))
    assert np.array_equal(back["x_B"].to_numpy(), table["x_B"], equal_nan=True)
    assert np.array_equal(back["y"].to_numpy(), table["y"])
    with pytest.raises(ValueError, match="column t has shape"):
        csv_text({"t": np.zeros(3)}, 4, True)

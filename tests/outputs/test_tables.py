"""The trajectory CSV: the text of np.savetxt, and read back to 15 digits."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ocp.outputs.tables import CSV_COLUMNS, read_csv, write_csv


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 40), st.just(len(CSV_COLUMNS))),
              elements=st.one_of(st.floats(-1e300, 1e300),  # 15 digits of 1.8e308 overflow
                                 st.sampled_from([np.nan, np.inf, -np.inf, -0.0]))))
def test_csv_is_savetxt_text(tmp_path_factory, table):
    d = tmp_path_factory.mktemp("csv")
    write_csv(d / "a.csv", table)
    np.savetxt(d / "b.csv", table, delimiter=",", header=",".join(CSV_COLUMNS), comments="",
               fmt="%.15g")
    assert (d / "a.csv").read_text() == (d / "b.csv").read_text()
    back = np.column_stack(list(read_csv(d / "a.csv").values()))
    np.testing.assert_allclose(back, table, rtol=1e-14, atol=0, equal_nan=True)

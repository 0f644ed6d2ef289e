"""The trajectory CSV: the text of np.savetxt, and read back to 15 digits."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ocp.outputs.tables import (
    CSV_COLUMNS,
    read_csv,
    shared_columns,
    trajectory_table,
    write_csv,
    write_trajectory_csv,
)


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


@settings(max_examples=30, deadline=None)
@given(n=st.integers(0, 30), seed=st.integers(0, 2**32 - 1))
def test_trajectory_csv_with_shared_columns_is_the_table_text(tmp_path_factory, n, seed):
    """write_trajectory_csv (the trajectory's columns formatted once for every method) writes
    what write_csv writes of trajectory_table."""
    rng = np.random.default_rng(seed)
    t, X, Q, tau, F, c = (rng.standard_normal(shape) * rng.choice([1e-6, 1.0, 1e6])
                          for shape in ((n,), (4, n), (5, n), (3, n), (3, n), (n,)))
    if n:
        X[0, 0], F[2, -1], c[0] = -0.0, np.nan, np.inf
    d = tmp_path_factory.mktemp("csv")
    write_csv(d / "a.csv", trajectory_table(t, X, Q, tau, F, c))
    write_trajectory_csv(d / "b.csv", shared_columns(t, X, F), Q, tau, c)
    assert (d / "a.csv").read_text() == (d / "b.csv").read_text()

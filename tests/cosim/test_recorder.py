"""The recorder's rows: copied in C where the native piece is built, packed with struct otherwise;
both give the same table, across chunk boundaries."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.results import recorder as R


def _fill(rec):
    rng = np.random.default_rng(5)
    rows = []
    for k in range(11):       # across chunks of 4 rows
        vals = rng.normal(size=3).tolist()
        if k == 3:
            vals[1] = math.nan
        if k == 7:
            vals[2] = -math.inf
        row = tuple(vals) if k % 2 else vals
        if k == 9:
            row = [1, 2, 3]    # ints are recorded as floats
        rec.append(0.1 * k, row)
        rows.append([0.1 * k, *map(float, row)])
    return np.array(rows)


@pytest.mark.parametrize("native", [True, False])
def test_rows_across_chunks_are_recorded_exactly(monkeypatch, native):
    if not native:
        monkeypatch.setattr(R, "_call_module", lambda: None)
    elif R._call_module() is None:
        pytest.skip("the native call module is not built")
    rec = R.Recorder([R.Column("a"), R.Column("b"), R.Column("c")], chunk_rows=4)
    assert (rec._put is not None) == native
    want = _fill(rec)
    got = rec.array()
    assert got.shape == (11, 4) and rec.rows == 11
    assert np.array_equal(got, want, equal_nan=True)


@pytest.mark.parametrize("native", [True, False])
def test_a_row_of_the_wrong_length_is_refused(monkeypatch, native):
    import struct

    if not native:
        monkeypatch.setattr(R, "_call_module", lambda: None)
    elif R._call_module() is None:
        pytest.skip("the native call module is not built")
    rec = R.Recorder([R.Column("a"), R.Column("b")])
    error, text = (ValueError, "3 values for 2 columns") if native else (struct.error, "expected 3 items")
    with pytest.raises(error, match=text):
        rec.append(0.0, [1.0, 2.0, 3.0])

"""Stability suite helpers: runs pinned to one Numba thread, so that each outcome reproduces bit for bit.

The pair passes sum per-thread row blocks in block order, so the thread count changes round-off, and a
run on the edge of stability can fail a step earlier or later with another thread count. One thread makes
the measured times in docs/reliability.md reproducible.
"""

from __future__ import annotations

import numba
import pytest


@pytest.fixture(autouse=True)
def one_numba_thread():
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(before)

"""Neighbour ids as unsigned integers, for the pair loops' gathers and scattered adds.

Numba gives a signed index Python's meaning: x[-1] is the last element. So every array access with a
signed id carries a compare and a select that wrap a negative id around, and a pair loop makes about a
dozen such accesses per pair (eleven in the gradient pass, twelve in the force pass). An unsigned id cannot
be negative, so its accesses carry none. The neighbour tables stay int32 (their builder and the
checkpoints are unchanged); the loops read each id through `uid`, a bit cast of the same 32 bits (ids are
below 2^31).

`uoff` does the same for an offset into a flat per-pair array (int64, as uint64).

Used by the loops that run per pair: the two pair passes (engine.kernels.density_gradient, .forces), the
ghosts' MLS (engine.kernels.ghosts) and the list build (engine.neighbors). Measured on the 0.01 m beach's
23 s state (62,464 particles, 1.28 M listed pairs), one thread, minimum of 30-40 calls each, bit for bit the
same results: the density-gradient pass 12.05 -> 11.10 ms, the force pass 8.75 -> 7.72 ms with `uid` and
7.59 -> 7.30 ms more with `uoff` on its pair cache, the ghosts 1.61 -> 1.39 ms, the list build
25.1 -> 23.5 ms.
"""

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def uid(j):
    """A neighbour id (int32, >= 0) as uint32, so that indexing with it skips negative-index wraparound."""
    return np.uint32(j)


@njit(cache=True, inline="always")
def uoff(o):
    """An offset into a flat array (>= 0) as uint64, for the same reason as `uid`."""
    return np.uint64(o)

"""wavetank engine: a 2-D weakly compressible delta-SPH numerical wave tank.

Imports numpy, numba and pydantic only; it opens no file and no socket.
"""

__version__ = "0.1.0"

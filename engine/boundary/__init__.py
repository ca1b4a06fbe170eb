"""Wave generation and absorption: the open relaxation boundary and its two reduced variants.

`make_boundary(sim)` returns the boundary object that the simulation loop calls
before each step, at mid-step and after each step.
"""

from engine.boundary.tank import WaveBoundary


def make_boundary(sim) -> WaveBoundary:
    return WaveBoundary(sim)

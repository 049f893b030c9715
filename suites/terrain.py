"""Seeded rough ground for the ``rough`` task: a heightfield of smooth-edged structures.

The first ``flat_length`` metres are flat (about five walking steps, paper Fig. 5); beyond that
the ground holds randomly placed rectangular structures whose height is at most ``max_height``.
Edges are cosine ramps so that the ground is bumpy, not a staircase of vertical cliffs.
"""
from __future__ import annotations

import numpy as np

#: Structures per square metre of rough ground (task kwarg ``density``).
DENSITY = 1.2


def structures(rng: np.random.RandomState, nrow: int, ncol: int, size_x: float, size_y: float,
               max_height: float, flat_length: float, density: float = DENSITY,
               ramp: float = 0.05) -> np.ndarray:
    """Heights in metres, shape ``[nrow, ncol]`` (rows along y, columns along x).

    The grid spans x in [-size_x, size_x] and y in [-size_y, size_y] around the patch centre, whose
    world x is ``size_x - 1`` (the patch starts 1 m behind the robot). ``density`` is structures
    per square metre of rough ground. Structures overlap by their maximum, so no point exceeds
    ``max_height``.
    """
    if max_height < 0:
        raise ValueError(f"max_height must be >= 0, got {max_height}")
    heights = np.zeros((nrow, ncol))
    if max_height == 0:
        return heights
    x = np.linspace(-1.0, 2 * size_x - 1.0, ncol)  # world x of each column
    y = np.linspace(-size_y, size_y, nrow)
    area = (x[-1] - flat_length) * 2 * size_y
    for _ in range(int(rng.poisson(density * area))):
        hx, hy = rng.uniform(0.1, 0.4), rng.uniform(0.1, 0.6)
        cx = rng.uniform(flat_length + hx + ramp, x[-1])  # wholly past the flat start
        cy = rng.uniform(-size_y, size_y)
        h = rng.uniform(0.3, 1.0) * max_height
        # 1 inside the rectangle, cosine ramp to 0 over `ramp` metres outside it.
        dx = np.clip((np.abs(x - cx) - hx) / ramp, 0.0, 1.0)
        dy = np.clip((np.abs(y - cy) - hy) / ramp, 0.0, 1.0)
        bump = h * np.outer(0.5 + 0.5 * np.cos(np.pi * dy), 0.5 + 0.5 * np.cos(np.pi * dx))
        heights = np.maximum(heights, bump)
    return heights

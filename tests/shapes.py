"""Loop shapes shared by the tests."""

import math

import numpy as np


def teardrop(n: int = 48) -> np.ndarray:
    """A hanging loop's shape [m] in the xy plane: a round bulb of radius 3 cm at the origin below a long
    narrow neck (12 cm) up to the crossing."""
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    neck = np.clip(np.sin(t), 0.0, None) ** 6
    return np.stack([0.03 * np.cos(t) * (1 - 0.8 * neck), 0.03 * np.sin(t) + 0.12 * neck, np.zeros(n)], axis=1)

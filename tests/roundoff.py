"""Numeric inputs moved by a few units in the last place, as another BLAS build would move them.

A test that compares with recorded numbers passes on the machine that recorded
them whatever its tolerance; on another machine the last bits of every matrix
product and factorization differ.  With ``python -m pytest --perturb-ulps N`` the
tests that take the ``perturb`` fixture run with their numeric inputs multiplied
by (1 + k eps), k a random integer in [-N, N] drawn per value from a generator
seeded by the test's id, and must reach the same verdicts: a tolerance tuned to
one machine's bits fails here first.  The machine's BLAS settings are not
touched (some processors need theirs for correct results).  Without the option
the fixture returns its input unchanged.
"""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np

__all__ = ["Perturbation"]

EPS = float(np.finfo(float).eps)


class Perturbation:
    """Multiply floats by (1 + k eps), k uniform in [-ulps, ulps]; the identity at ulps = 0."""

    def __init__(self, ulps: int = 0, seed: int = 0, name: str = "") -> None:
        if ulps < 0:
            raise ValueError("ulps must be >= 0")
        self.ulps = ulps
        self.rng = np.random.default_rng([seed, zlib.crc32(name.encode())])

    def __bool__(self) -> bool:
        return self.ulps > 0

    def __call__(self, value: Any) -> Any:
        """``value`` (a float or an array of floats) perturbed; zeros, integers and non-finite values stay."""
        if not self.ulps:
            return value
        if isinstance(value, float):
            return float(value * (1 + EPS * int(self.rng.integers(-self.ulps, self.ulps + 1))))
        array = np.asarray(value)
        if not np.issubdtype(array.dtype, np.floating):
            return value
        k = self.rng.integers(-self.ulps, self.ulps + 1, size=array.shape)
        return array * (1 + EPS * k)

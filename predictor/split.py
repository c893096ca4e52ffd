"""The 70/15/15 train / validation / test split, by scenario (never by sample).

A scenario's split is a function of the seed and its own id only: ``blake2b(f"{seed}:{id}")``
read as a number in [0, 1) is compared with the cumulative fractions. So a scenario lands in
the same split whatever other scenarios a dataset holds (adding scenarios moves none), and
training and evaluation, which both call :func:`split_by_scenario`, always agree.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from .errors import ConfigError, InputError

__all__ = ["SPLITS", "split_by_scenario", "scenario_unit"]

SPLITS = ("train", "val", "test")
"""The split names, in the order of ``fractions``."""


def scenario_unit(scenario_id: str, seed: int = 0) -> float:
    """The scenario's position in [0, 1): the first 8 bytes of ``blake2b(f"{seed}:{id}")``
    as an unsigned integer over 2**64."""
    digest = hashlib.blake2b(f"{seed}:{scenario_id}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "big") / 2.0 ** 64


def split_by_scenario(scenario_ids, *, seed: int = 0,
                      fractions: tuple[float, float, float] = (0.7, 0.15, 0.15)
                      ) -> dict[str, np.ndarray]:
    """Boolean masks ``{"train", "val", "test"}``, each of shape (n,), over `scenario_ids`.

    Parameters
    ----------
    scenario_ids : array-like of str, shape (n,)
        The scenario of each sample (window); repeated ids are hashed once.
    seed : int
        Selects one of many equally good splits.
    fractions : three floats >= 0 summing to 1
        Expected shares of *scenarios* in train, val and test.

    Every sample of a scenario is in exactly one split.
    """
    if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)):
        raise ConfigError(f"The 'seed' parameter of split_by_scenario must be an int. "
                          f"Got {seed!r} instead.")
    try:
        fr = tuple(float(f) for f in fractions)
    except (TypeError, ValueError):
        raise ConfigError(f"The 'fractions' parameter of split_by_scenario must be three "
                          f"numbers in [0, 1] summing to 1. Got {fractions!r} instead.") from None
    if (len(fr) != 3 or not all(math.isfinite(f) and 0.0 <= f <= 1.0 for f in fr)
            or abs(sum(fr) - 1.0) > 1e-9):
        raise ConfigError(f"The 'fractions' parameter of split_by_scenario must be three "
                          f"numbers in [0, 1] summing to 1. Got {fractions!r} instead.")
    ids = np.asarray(scenario_ids, dtype=object)
    if ids.ndim != 1:
        raise InputError(f"split_by_scenario: scenario_ids must have shape (n,), "
                         f"got {ids.shape}")
    unique, inverse = np.unique(ids.astype(str), return_inverse=True)
    unit = np.array([scenario_unit(s, int(seed)) for s in unique])[inverse] \
        if len(unique) else np.zeros(0)
    edges = np.cumsum(fr)
    which = np.searchsorted(edges[:2], unit, side="right")  # 0 train, 1 val, 2 test
    return {name: which == k for k, name in enumerate(SPLITS)}

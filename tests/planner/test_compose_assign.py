"""Hungarian assignment: optimal against brute force on small cases."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.compose import hungarian


def _cost(starts: np.ndarray, goals: np.ndarray, perm) -> float:
    return float(((starts - goals[list(perm)]) ** 2).sum())


@settings(max_examples=60, deadline=None)
@given(n=st.integers(min_value=1, max_value=7), seed=st.integers(min_value=0, max_value=2**31 - 1))
def test_hungarian_matches_brute_force(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    starts, goals = rng.uniform(-20, 20, (n, 3)), rng.uniform(-20, 20, (n, 3))
    perm = hungarian(starts, goals)
    assert sorted(perm.tolist()) == list(range(n))  # a permutation
    best = min(_cost(starts, goals, p) for p in itertools.permutations(range(n)))
    assert abs(_cost(starts, goals, perm) - best) < 1e-9 * max(1.0, best)


def test_hungarian_undoes_a_shuffle() -> None:
    rng = np.random.default_rng(3)
    goals = rng.uniform(-50, 50, (40, 3))
    shuffle = rng.permutation(40)
    perm = hungarian(goals[shuffle] + rng.normal(0, 0.01, (40, 3)), goals)
    np.testing.assert_array_equal(perm, shuffle)

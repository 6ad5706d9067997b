"""The interpreted (NumPy reference) kinematic step's small-system shortcuts give the same bits
as its array form: one 3 x 3 system solved in plain floats by ``_solve_sym3``'s own formula."""

from __future__ import annotations

import numpy as np

from hylos.sim.kinematic_step import _solve_sym3


def test_one_system_in_floats_is_the_array_forms_bits():
    rng = np.random.default_rng(7)
    for k in range(300):
        M = rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(-3, 3)
        A = M @ M.T + (1e-6 if k % 3 else 0.0) * np.eye(3)
        if k % 50 == 0:
            A = np.outer(M[0], M[0]) + 1e-9 * np.eye(3)  # near-singular: the LU fallback
        b = rng.normal(size=3)
        both = _solve_sym3(np.stack([A, A]), np.stack([b, b]))  # the array form (2 systems)
        for shape in ((3, 3), (1, 3, 3), (1, 1, 3, 3)):
            one = _solve_sym3(A.reshape(shape), b.reshape(shape[:-1]))  # plain floats
            assert one.shape == shape[:-1]
            assert np.array_equal(one.reshape(3), both[0]), k

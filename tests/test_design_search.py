"""Tests of :func:`planarm.design.max_inertia`'s remembered grid search: a repeated
search gives the bits of a fresh one, returns arrays of its own, and tells apart
arms and resolutions."""

from __future__ import annotations

import numpy as np

from planarm import PlanarArm, design
from planarm.dynamics import mass_matrix


def fresh(arm, **kw):
    design._searched.clear()
    return design.max_inertia(arm, **kw)


def test_a_repeated_search_equals_a_fresh_one_bit_for_bit():
    arm = PlanarArm.seed()
    first = fresh(arm)
    again = design.max_inertia(arm)
    assert design._searched            # remembered
    np.testing.assert_array_equal(again.m_max, first.m_max)
    np.testing.assert_array_equal(again.q_at_max, first.q_at_max)
    assert again.samples == first.samples == 73 ** 2


def test_the_maxima_are_the_diagonal_of_m_at_the_configurations_returned():
    arm = PlanarArm.seed()
    found = design.max_inertia(arm)
    for i in range(arm.n):
        assert mass_matrix(arm, found.q_at_max[i])[i, i] == found.m_max[i]


def test_each_call_returns_arrays_of_its_own():
    arm = PlanarArm.seed()
    a = design.max_inertia(arm)
    a.m_max[:] = -1.0
    a.q_at_max[:] = 99.0
    b = design.max_inertia(arm)
    assert np.all(b.m_max > 0) and np.all(np.abs(b.q_at_max) <= np.pi)


def test_arms_and_resolutions_are_told_apart():
    arm = PlanarArm.seed()
    heavier = PlanarArm(lengths=arm.lengths, masses=arm.masses * 2, com=arm.com,
                        inertia=arm.inertia)
    base = design.max_inertia(arm)
    np.testing.assert_array_equal(design.max_inertia(heavier).m_max,
                                  fresh(heavier).m_max)
    np.testing.assert_array_equal(design.max_inertia(arm).m_max, base.m_max)
    coarse = design.max_inertia(arm, resolution=5)
    assert coarse.samples == 25
    np.testing.assert_array_equal(coarse.q_at_max, fresh(arm, resolution=5).q_at_max)


def test_the_remembered_searches_are_bounded():
    arm = PlanarArm.seed()
    design._searched.clear()
    for r in range(3, 3 + design._CACHE_SIZE + 4):
        design.max_inertia(arm, resolution=r)
    assert len(design._searched) == design._CACHE_SIZE


def test_the_3_link_grid_is_the_compiled_kernels_bit_for_bit_on_random_arms():
    rng = np.random.default_rng(7)
    axis = np.linspace(-np.pi, np.pi, 41)
    g = np.meshgrid(axis, axis, indexing="ij")
    Q = np.column_stack([np.zeros(g[0].size), g[0].ravel(), g[1].ravel()])
    for _ in range(50):
        L = rng.uniform(0.1, 2.0, 3)
        arm = PlanarArm(lengths=L, masses=rng.uniform(0.1, 5.0, 3),
                        com=L * rng.uniform(0.0, 1.0, 3), inertia=rng.uniform(0.01, 1.0, 3))
        kernel = np.diagonal(mass_matrix(arm, Q), axis1=1, axis2=2)
        np.testing.assert_array_equal(design._diagonal_3(arm.params, axis), kernel)
        found = fresh(arm, resolution=41)
        idx = np.argmax(kernel, axis=0)
        np.testing.assert_array_equal(found.m_max, kernel[idx, np.arange(3)])
        np.testing.assert_array_equal(found.q_at_max, Q[idx])

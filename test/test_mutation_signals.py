"""The chapter 2 trajectory and joint-velocity filter against hand statements (issue 22)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wam_control.filters import FilteredBackwardDifference
from wam_control.trajectories import CircleTrajectory


def test_circle_and_its_derivatives_in_closed_form() -> None:
    """p_d = c + r (cos wt, sin wt); p_d^(k) = r w^k (cos, sin)(wt + k pi / 2)."""
    traj = CircleTrajectory(center=(0.4, -0.1), radius=0.3, omega=1.7)
    for t in (0.0, 0.37, 2.0, 11.5):
        c, s = math.cos(1.7 * t), math.sin(1.7 * t)
        expected = [
            (0.4 + 0.3 * c, -0.1 + 0.3 * s),
            (-0.3 * 1.7 * s, 0.3 * 1.7 * c),
            (-0.3 * 1.7**2 * c, -0.3 * 1.7**2 * s),
            (0.3 * 1.7**3 * s, -0.3 * 1.7**3 * c),
        ]
        np.testing.assert_allclose(traj.derivatives(t, order=3), expected, atol=1e-14)
        np.testing.assert_allclose(traj.derivatives(t), expected[:3], atol=1e-14)
    assert traj.derivatives(1.0, order=0).shape == (1, 2)


def test_experiment_circle_starts_where_the_text_says() -> None:
    np.testing.assert_allclose(CircleTrajectory().derivatives(0.0)[0], [0.75, 0.25], atol=1e-15)
    np.testing.assert_allclose(CircleTrajectory().derivatives(0.0)[1], [0.0, 0.4], atol=1e-15)


def test_filtered_backward_difference_by_hand() -> None:
    """v_k = v_{k-1} + a ((q_k - q_{k-1}) / dt - v_{k-1}), a = dt / (dt + 1 / (2 pi f_c))."""
    dt = 0.01
    f = FilteredBackwardDifference(2, 1.0 / (2.0 * math.pi * 3.0 * dt))  # a = 1/4
    np.testing.assert_array_equal(f.update(np.array([1.0, 2.0]), dt), [0.0, 0.0])
    np.testing.assert_allclose(f.update(np.array([1.1, 1.8]), dt), [2.5, -5.0])  # raw 10, -20
    np.testing.assert_allclose(f.update(np.array([1.1, 1.8]), dt), [1.875, -3.75])  # raw 0
    np.testing.assert_allclose(f.update(np.array([7.0, 7.0]), 0.0), [1.875, -3.75])  # held
    np.testing.assert_allclose(f.update(np.array([7.0, 7.0]), dt), [1.875 * 0.75, -3.75 * 0.75])
    f.reset()
    np.testing.assert_array_equal(f.velocity, [0.0, 0.0])
    np.testing.assert_array_equal(f.update(np.array([3.0, 3.0]), dt), [0.0, 0.0])
    np.testing.assert_allclose(f.update(np.array([3.04, 3.0]), dt), [1.0, 0.0])
    assert f.cutoff_hz == pytest.approx(1.0 / (2.0 * math.pi * 3.0 * dt))
    with pytest.raises(ValueError, match=r"^cutoff_hz must be positive$"):
        FilteredBackwardDifference(2, 0.0)
    # a sample of the wrong length is an error, not a shorter difference
    with pytest.raises(ValueError):
        f.update(np.array([3.0, 3.0, 3.0]), dt)
    # any positive cutoff, below 1 Hz too: 1 / (2 pi f_c) = 1 s, so a = 1/2 at dt = 1 s
    slow = FilteredBackwardDifference(1, 1.0 / (2.0 * math.pi))
    slow.update(np.array([0.0]), 1.0)
    np.testing.assert_allclose(slow.update(np.array([1.0]), 1.0), [0.5])

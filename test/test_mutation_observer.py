"""The chapter 3 velocity observer (octarm_control/velocity_observer.py) against its statement:
sgn(0) = 0 in the second line, the zero state before the first sample, the gain conditions
(issue 22)."""

from __future__ import annotations

import pytest

from octarm_control.velocity_observer import VelocityObserver, sgn


def test_signum_of_the_second_line() -> None:
    assert [sgn(x) for x in (-2.0, -0.5, -1e-300, 0.0, -0.0, 1e-300, 0.5, 2.0)] == [
        -1.0,
        -1.0,
        -1.0,
        0.0,
        0.0,
        1.0,
        1.0,
        1.0,
    ]


def test_constant_length_leaves_the_observer_at_rest() -> None:
    """q constant from the first sample: q_tilde = 0, so v = 0 and p' = K1 sgn(0) + K2 0 = 0."""
    ob = VelocityObserver(2, 60.0, 50.0, 900.0)
    ob.update([3.0, -1.0], 0.0)
    for _ in range(5):
        assert ob.update([3.0, -1.0], 0.002) == [0.0, 0.0]
    assert ob.q_hat == [3.0, -1.0]
    assert ob.p == [0.0, 0.0]


def test_state_before_the_first_sample_is_zero() -> None:
    ob = VelocityObserver(3, 2.0, 3.0, 5.0)
    assert (ob.velocity, ob.q_hat, ob.p) == ([0.0] * 3, [0.0] * 3, [0.0] * 3)
    ob.update([1.0, 2.0, 3.0], 0.0)
    ob.update([2.0, 2.0, 1.0], 0.1)
    ob.reset()
    assert (ob.velocity, ob.q_hat, ob.p) == ([0.0] * 3, [0.0] * 3, [0.0] * 3)


def test_gain_conditions() -> None:
    """K0 > 0, K1 >= 0, K2 > 0: small positive gains and K1 = 0 are valid."""
    ob = VelocityObserver(1, 0.5, 0.0, 0.5)
    assert (ob.k0, ob.k1, ob.k2) == (0.5, 0.0, 0.5)
    for k in ((0.0, 1.0, 1.0), (-1.0, 1.0, 1.0), (1.0, -0.1, 1.0), (1.0, 1.0, 0.0)):
        with pytest.raises(ValueError, match=r"^need K0 > 0, K1 >= 0, K2 > 0$"):
            VelocityObserver(1, *k)

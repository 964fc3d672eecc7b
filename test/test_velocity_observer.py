"""The chapter 3 velocity observer (octarm_control/velocity_observer.py): its discrete update
against the observer's equations (Xian, de Queiroz, Dawson and McIntyre, Automatica 40(4),
2004) stepped by hand, its estimate on an encoder-quantised sinusoid, and the compiled cycle's
copy against the Python one."""

from __future__ import annotations

import numpy as np
import pytest

from octarm_control import nn_rise_compiled as nc
from octarm_control.nn_rise_cycle import SIGNALS, NnRiseCycle
from octarm_control.nn_rise_params import NN_RISE_PARAMS
from octarm_control.velocity import FilteredDifference
from octarm_control.velocity_observer import VelocityObserver

DT = 0.002  # the rig's 500 Hz
DT_NS = 2_000_000
RESOLUTION_CM = 0.01  # the model's string encoders: 0.1 mm per count (README_octarm.md)


def test_discrete_update_is_the_observer_stepped_by_hand():
    """K0 = 2, K1 = 3, K2 = 5, dt = 0.1, q = 0, 1, 1, 2, 0: with q~ = q - q_hat,
    v = p + K0 q~, q_hat += dt v, p += dt (K1 sgn q~ + K2 q~), worked out on paper."""
    ob = VelocityObserver(1, 2.0, 3.0, 5.0)
    assert ob.update([0.0], 0.0) == [0.0]  # first sample: q_hat = q, p = 0, v = 0
    hand = [  # (v_k, q_hat_k+1, p_k+1)
        (2.0, 0.2, 0.8),  # q~ = 1
        (2.4, 0.44, 1.5),  # q~ = 0.8
        (4.62, 0.902, 2.58),  # q~ = 1.56
        (0.776, 0.9796, 1.829),  # q~ = -0.902: sgn -1
    ]
    for q, (v, q_hat, p) in zip((1.0, 1.0, 2.0, 0.0), hand, strict=True):
        assert ob.update([q], 0.1)[0] == pytest.approx(v, abs=1e-12)
        assert ob.q_hat[0] == pytest.approx(q_hat, abs=1e-12)
        assert ob.p[0] == pytest.approx(p, abs=1e-12)
    # dt <= 0 (a repeated stamp) changes nothing; reset() starts over
    before = (list(ob.velocity), list(ob.q_hat), list(ob.p))
    ob.update([5.0], 0.0)
    assert (ob.velocity, ob.q_hat, ob.p) == before
    ob.reset()
    assert ob.update([7.0], 0.1) == [0.0] and ob.q_hat == [7.0]
    with pytest.raises(ValueError, match="expected 1"):
        ob.update([1.0, 2.0], 0.1)
    with pytest.raises(ValueError, match="K0"):
        VelocityObserver(1, 0.0, 1.0, 1.0)


def _errors(est, amplitude: float, omega: float, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """|estimate - true derivative| on 40 cm + A sin(w t), quantised to RESOLUTION_CM."""
    t = np.arange(0.0, seconds, DT)
    q = np.round((40.0 + amplitude * np.sin(omega * t)) / RESOLUTION_CM) * RESOLUTION_CM
    v = amplitude * omega * np.cos(omega * t)
    out = np.array([est.update([q[k]], DT if k else 0.0)[0] for k in range(t.size)])
    return t, np.abs(out - v)


@pytest.mark.parametrize(
    "amplitude, omega",
    [(3.0, 0.12 * np.pi), (1.0, 2.0 * np.pi)],  # section 3's trajectory; 1 cm at 1 Hz
)
def test_estimate_on_a_quantised_sinusoid(amplitude, omega):
    """Default gains (K0 = 60, K1 = 50, K2 = 900), 0.1 mm counts at 500 Hz: from 0.2 s on the
    estimate is within 1.0 cm/s of the true derivative (a differenced count alone is 5 cm/s),
    RMS below 0.3 cm/s, and its RMS error is under half the default filtered difference's."""
    p = NN_RISE_PARAMS.snapshot()
    k = (p["velocity.observer.k0"], p["velocity.observer.k1"], p["velocity.observer.k2"])
    t, e_obs = _errors(VelocityObserver(1, *k), amplitude, omega, 10.0)
    _, e_fd = _errors(FilteredDifference(1, p["velocity_filter.cutoff_hz"]), amplitude, omega, 10.0)
    after = t >= 0.2
    assert e_obs[after].max() < 1.0
    rms_obs = np.sqrt(np.mean(e_obs[after] ** 2))
    assert rms_obs < 0.3
    assert rms_obs < 0.5 * np.sqrt(np.mean(e_fd[after] ** 2))


def test_linear_part_alone_lags_by_the_second_order_filter():
    """K1 = 0 leaves the linear observer v = s (K0 s + K2) / (s^2 + K0 s + K2) q: on an exact
    sinusoid its steady error is that transfer function's, |1 - H(jw)| |q'| (to the Euler
    step's rounding)."""
    k0, k2, w = 60.0, 900.0, 2.0 * np.pi
    ob = VelocityObserver(1, k0, 0.0, k2)
    t = np.arange(0.0, 5.0, DT)
    est = np.array([ob.update([np.sin(w * tk)], DT if i else 0.0)[0] for i, tk in enumerate(t)])
    err = np.abs(est - w * np.cos(w * t))[t >= 2.0].max()
    s = 1j * w
    expected = abs(1.0 - (k0 * s + k2) / (s * s + k0 * s + k2)) * w
    assert err == pytest.approx(expected, rel=0.05)


def test_buffered_observer_equals_the_observer():
    rng = np.random.default_rng(40)
    buffer = np.zeros(nc.S_SIZE)
    fast, ref = (
        nc.BufferedObserver(buffer, 60.0, 50.0, 900.0),
        VelocityObserver(9, 60.0, 50.0, 900.0),
    )
    for _ in range(300):
        q, dt = rng.normal(size=9), float(rng.choice([0.0, 0.002, 0.004]))
        np.testing.assert_array_equal(fast.update(q, dt), ref.update(q, dt))
    np.testing.assert_array_equal(fast.q_hat, ref.q_hat)
    np.testing.assert_array_equal(fast.p, ref.p)
    fast.reset()
    ref.reset()
    assert not fast._started
    np.testing.assert_array_equal(fast.update(np.ones(9), 0.002), ref.update(np.ones(9), 0.002))


def _cycle(compiled: bool, params: dict) -> NnRiseCycle:
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(nc.REFERENCE_ENV, "0" if compiled else "1")
        c = NnRiseCycle(NN_RISE_PARAMS.snapshot(params))
    assert c.compiled is compiled
    return c


def test_compiled_cycle_with_the_observer_equals_the_reference():
    """velocity.source = observer through both paths: the velocity to the bit (it is the
    observer's, not the filter's), every signal to rounding, gains changed mid-run."""
    params = {"velocity.source": "observer", "network.enabled": True}
    c = {b: _cycle(b, params) for b in (False, True)}
    assert isinstance(c[True].velocity, nc.BufferedObserver)
    assert isinstance(c[False].velocity, VelocityObserver)
    t = np.arange(1000) * DT
    qd = np.array([c[False].trajectory.derivatives(tk)[0] for tk in t])
    lengths = np.round((qd + 0.5 * np.exp(-t)[:, None] * np.cos(3 * t)[:, None]) / 1e-2) * 1e-4
    shadow = VelocityObserver(9, 60.0, 50.0, 900.0)
    for k, q in enumerate(lengths):
        if k == 500:
            change = {"velocity.observer.k0": 40.0, "velocity.observer.k1": 10.0}
            for cy in c.values():
                cy.set_params(NN_RISE_PARAMS.apply(cy.params, change))
            shadow.set_gains(40.0, 10.0, 900.0)
        ref, fast = c[False].update(k * DT_NS, q), c[True].update(k * DT_NS, q)
        a, b = c[True].signals().copy(), c[False].signals().copy()
        v = shadow.update((100.0 * q).tolist(), DT if k else 0.0)
        np.testing.assert_array_equal(SIGNALS.unpack(a, "q_dot_cm_s"), v)
        np.testing.assert_array_equal(SIGNALS.unpack(b, "q_dot_cm_s"), v)
        for group, sl in SIGNALS.slices.items():
            scale = max(1.0, np.abs(b[sl]).max())
            np.testing.assert_allclose(a[sl], b[sl], rtol=1e-12, atol=1e-12 * scale, err_msg=group)
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-10)


def test_default_source_is_the_filtered_difference():
    p = NN_RISE_PARAMS.snapshot()
    assert p["velocity.source"] == "filtered_difference"
    assert isinstance(_cycle(True, {}).velocity, nc.BufferedDifference)
    with pytest.raises(Exception, match="one of"):
        NN_RISE_PARAMS.snapshot({"velocity.source": "kalman"})

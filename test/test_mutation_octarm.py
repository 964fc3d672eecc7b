"""The chapter 3 law, network, velocity estimate and trajectory against hand statements of
(3.6)-(3.20) (issue 22: tests that kill wrong equations). Every expected value is written out
here from the equations, per actuator, with distinct gains per actuator so that a term taken
from the wrong actuator shows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control_core.neural_network import (
    DirtyDerivative,
    NetworkGains,
    TwoLayerNetwork,
    saturate,
    sigmoid,
)
from octarm_control.nn_rise import NnRiseController, NnRiseGains
from octarm_control.trajectory import OctarmTrajectory
from octarm_control.velocity import FilteredDifference

KS = np.arange(1.0, 10.0)  # distinct per actuator
BETA = np.linspace(0.5, 4.5, 9)


def gains(**kw: object) -> NnRiseGains:
    base: dict = dict(
        ks=KS, lambda_1=2.0, lambda_2=3.0, beta=BETA, epsilon=0.05, xi_min=0.3, xi_max=0.7
    )
    base.update(kw)
    return NnRiseGains(**base)


def sample(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    qd = rng.normal(size=(4, 9))
    qd[0] += 30.0
    q = qd[0] + rng.normal(scale=0.2, size=9)
    q_dot = qd[1] + rng.normal(scale=0.3, size=9)
    return qd, q, q_dot


def test_rise_law_state_by_hand_over_three_samples() -> None:
    """(3.6), (3.7), (3.9), the dirty derivative (3.17)-(3.18), sat(), M_e, M_u (3.19)-(3.20)."""
    g = gains(network_enabled=False)
    c = NnRiseController(5, g)
    rng = np.random.default_rng(36)
    ks1 = KS + 1.0
    int_r, eta, m_e, m_u = np.zeros(9), None, 0.0, 0.0
    e2_0 = None
    for k, dt in enumerate((0.01, 0.2, 0.02)):  # 0.2 > epsilon: the Euler step is clamped
        qd, q, q_dot = sample(rng)
        if k == 0:  # actuator 0 exactly on the trajectory: e_2 = 0, sgn(0) = 0
            q[0], q_dot[0] = qd[0, 0], qd[1, 0]
        u = np.array(c.compute(qd, q, q_dot, g))
        e1 = qd[0] - q  # (3.6)
        e2 = (qd[1] - q_dot) + g.lambda_1 * e1  # (3.7)
        if e2_0 is None:
            e2_0 = eta = e2.copy()
        zeta = (e2 - eta) / g.epsilon  # (3.17)
        np.testing.assert_allclose(c.e1, e1, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(c.e2, e2, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(c.e2_0, e2_0, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(c.zeta, zeta, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(u, ks1 * (e2 - e2_0) + int_r, rtol=1e-10, atol=1e-10)  # (3.9)
        np.testing.assert_allclose(c.learn, np.clip(e2 + zeta, -0.3, 0.7), rtol=1e-9, atol=1e-9)
        assert not c.f_hat.any()
        c.integrate(dt, g)
        int_r = int_r + dt * (g.lambda_2 * ks1 * e2 + BETA * np.sign(e2))
        eta = eta + min(dt, g.epsilon) * zeta  # (3.18)
        m_e += dt * float(e1 @ e1)  # (3.19)
        m_u += dt * float(u @ u)  # (3.20)
        np.testing.assert_allclose(c.int_r, int_r, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(c.eta, eta, rtol=1e-10, atol=1e-12)
        assert c.M_e == pytest.approx(m_e, rel=1e-12)
        assert c.M_u == pytest.approx(m_u, rel=1e-12, abs=1e-15)
        assert not any(c.int_f)
    assert c.int_r[0] != 0.0  # moved at the later samples
    c.reset()
    assert c.M_e == 0.0 and c.M_u == 0.0 and not any(c.int_r) and not any(c.e2_0)


def test_network_feedforward_and_its_integral_by_hand() -> None:
    """(3.10)-(3.11): f_hat = W^T sigma(V^T x), x = [1, q_d, q_d', q_d'', q_d''']; int f_hat
    enters u (3.9); the weights move by (3.15)-(3.16) with the network gains of the gains given
    to integrate(), driven by sat(e_2 + zeta)."""
    net_gains = NetworkGains(gamma_w=3.0, gamma_v=7.0, alpha_w=0.5, alpha_v=0.25)
    g = gains(network=net_gains)
    c = NnRiseController(4)  # built with the default network gains: integrate() must switch
    rng = np.random.default_rng(310)
    c.net.W[:] = rng.normal(size=c.net.W.shape)
    c.net.V[:] = 0.1 * rng.normal(size=c.net.V.shape)
    W0, V0 = c.net.W.copy(), c.net.V.copy()
    qd, q, q_dot = sample(rng)
    u0 = np.array(c.compute(qd, q, q_dot, g))
    x = np.concatenate([[1.0], qd.ravel()])
    sigma = 1.0 / (1.0 + np.exp(-(V0.T @ x)))  # (3.12)-(3.13)
    f_hat = W0.T @ sigma
    np.testing.assert_allclose(c.f_hat, f_hat, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(u0, np.zeros(9))  # first sample: e_2 = e_2(t0), no integral
    s = np.array(c.learn)
    dt = 0.004
    c.integrate(dt, g)
    np.testing.assert_allclose(c.int_f, dt * f_hat, rtol=1e-12, atol=1e-15)
    w_dot = -0.5 * W0 + 3.0 * np.outer(sigma, s)  # (3.15)
    v_dot = -0.25 * V0 + 7.0 * np.outer(x, (sigma * (1 - sigma)) * (W0 @ s))  # (3.16)
    np.testing.assert_allclose(c.net.W, W0 + dt * w_dot, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(c.net.V, V0 + dt * v_dot, rtol=1e-12, atol=1e-12)
    # The next u carries int f_hat (3.9)
    u1 = np.array(c.compute(qd, q, q_dot, g))
    np.testing.assert_allclose(u1, dt * f_hat + np.array(c.int_r), rtol=1e-12, atol=1e-12)
    # Off: f_hat = 0 and the weights stay; int f_hat stays in u
    off = gains(network_enabled=False, network=net_gains)
    W1 = c.net.W.copy()
    u2 = np.array(c.compute(qd, q, q_dot, off))
    assert not c.f_hat.any()
    c.integrate(dt, off)
    np.testing.assert_array_equal(c.net.W, W1)
    np.testing.assert_allclose(c.int_f, dt * f_hat, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(u2, u1, rtol=1e-12, atol=1e-12)


def test_qd_input_rows_feed_the_network_without_a_copy() -> None:
    c = NnRiseController(3)
    g = gains()
    rng = np.random.default_rng(311)
    c.net.W[:] = rng.normal(size=c.net.W.shape)
    c.net.V[:] = 0.1 * rng.normal(size=c.net.V.shape)
    qd, q, q_dot = sample(rng)
    c.qd_input[:] = qd
    c.compute(c.qd_input, q, q_dot, g)
    x = np.concatenate([[1.0], qd.ravel()])
    np.testing.assert_allclose(c.f_hat, c.net.W.T @ (1 / (1 + np.exp(-(c.net.V.T @ x)))))


def test_gains_keep_the_per_actuator_factors() -> None:
    g = gains()
    assert g._ks1 == (KS + 1.0).tolist()
    assert g._l2ks1 == (3.0 * (KS + 1.0)).tolist()
    assert g._beta == BETA.tolist()
    assert g.ks.shape == (9,) and g.beta.shape == (9,)


def test_two_stage_filtered_difference_by_hand() -> None:
    """velocity.py: two first-order stages, a = dt / (dt + 1 / (2 pi f_c)) = 1/2 here."""
    dt = 0.01
    f = FilteredDifference(2, 1.0 / (2.0 * math.pi * dt))
    np.testing.assert_array_equal(f.update([1.0, 2.0], dt), [0.0, 0.0])  # nothing to difference
    np.testing.assert_allclose(f.update([1.1, 1.9], dt), [2.5, -2.5])  # raw 10: stage 5, v 2.5
    np.testing.assert_allclose(f.update([1.1, 1.9], dt), [2.5, -2.5])  # raw 0: stage 2.5
    np.testing.assert_allclose(f.update([1.2, 1.8], dt), [4.375, -4.375])  # stage 6.25
    np.testing.assert_allclose(f.update([5.0, 5.0], 0.0), [4.375, -4.375])  # dt = 0: held
    # from the sample held at dt = 0: raw 10, stage 6.25 -> 8.125, v 4.375 -> 6.25
    np.testing.assert_allclose(f.update([5.1, 4.9], dt), [6.25, -6.25])
    with pytest.raises(ValueError, match="expected 2 values"):
        f.update([1.0], dt)
    f.reset()
    np.testing.assert_array_equal(f.update([9.0, 9.0], dt), [0.0, 0.0])  # restarts
    np.testing.assert_allclose(f.update([9.1, 9.0], dt), [2.5, 0.0])
    with pytest.raises(ValueError, match=r"^cutoff_hz must be positive$"):
        FilteredDifference(2, 0.0)
    # any positive cutoff, below 1 Hz too: 1 / (2 pi f_c) = 1 s, so a = 1/2 at dt = 1 s
    slow = FilteredDifference(1, 1.0 / (2.0 * math.pi))
    slow.update([0.0], 1.0)
    np.testing.assert_allclose(slow.update([1.0], 1.0), [0.25])  # raw 1: stage 0.5, v 0.25


def test_trajectory_is_the_closed_form() -> None:
    """q_d,ki = l_min,k + a l_k + A a sin(w_k t + 2 pi i / 3), a = 1 - exp(-c t), w_k =
    w_1 2^(k-1), and its derivatives by the Leibniz rule, written out per element."""
    traj = OctarmTrajectory(
        l_min=(20.0, 21.0, 22.0), extension=(8.0, 7.0, 5.0), amplitude=3.0, rate=0.5
    )
    c = 0.5
    for t in (0.0, 0.7, 5.0):
        d = traj.derivatives(t)
        e = math.exp(-c * t)
        a = (1 - e, c * e, -c * c * e, c**3 * e)
        for k in range(3):
            w = 0.03 * math.pi * 2.0**k
            for i in range(3):
                ph = w * t + 2 * math.pi * (i + 1) / 3
                g = [3.0 * w**n * math.sin(ph + n * math.pi / 2) for n in range(4)]
                ll = (8.0, 7.0, 5.0)[k]
                binom = ((1,), (1, 1), (1, 2, 1), (1, 3, 3, 1))
                for n in range(4):
                    expected = sum(binom[n][m] * a[m] * g[n - m] for m in range(n + 1))
                    expected += a[n] * ll + (20.0 + k if n == 0 else 0.0)
                    assert d[n, 3 * k + i] == pytest.approx(expected, rel=1e-12, abs=1e-12)
    out = np.empty((4, 9))
    assert traj.derivatives(1.0, out) is out


def test_gains_take_any_nine_values_as_float_vectors() -> None:
    g = gains(ks=np.arange(1, 10).reshape(3, 3), beta=np.ones((3, 3), dtype=int))
    for v in (g.ks, g.beta):
        assert isinstance(v, np.ndarray) and v.shape == (9,) and v.dtype == np.float64
    np.testing.assert_array_equal(g.ks, np.arange(1.0, 10.0))
    assert g._beta == [1.0] * 9 and g._ks1 == np.arange(2.0, 11.0).tolist()
    with pytest.raises(ValueError):
        gains(ks=np.ones(8))


def test_controller_defaults_are_the_experiments() -> None:
    """15 hidden neurons (chapter 3's network) and the network gains of the gains given."""
    c = NnRiseController()
    assert c.net.n_hidden == 15 and c.net.n_inputs == 37 and c.net.n_outputs == 9
    custom = NetworkGains(gamma_w=1.0, gamma_v=2.0, alpha_w=0.0, alpha_v=0.0)
    assert NnRiseController(5, gains(network=custom)).net.gains is custom
    assert NnRiseController(5).net.gains == NetworkGains()


def test_network_gains_refuse_negative_nan_and_inf() -> None:
    """(3.15)-(3.16) need finite gains >= 0; 0 is allowed (no leakage, or no learning)."""
    NetworkGains(gamma_w=0.0, gamma_v=0.0, alpha_w=0.0, alpha_v=0.0)
    for bad in (-1e-9, math.nan, math.inf):
        for name in ("gamma_w", "gamma_v", "alpha_w", "alpha_v"):
            with pytest.raises(ValueError, match=rf"^{name} must be finite and >= 0, got "):
                NetworkGains(**{name: bad})


def test_sigmoid_of_integers_and_into_a_buffer() -> None:
    np.testing.assert_allclose(sigmoid(np.array([0, 2])), [0.5, 1 / (1 + math.exp(-2))])
    buf = np.empty(2)
    assert sigmoid(np.array([-1.0, 1.0]), buf) is buf
    np.testing.assert_allclose(buf, [1 / (1 + math.e), 1 / (1 + 1 / math.e)])


def test_saturate_bounds_are_magnitudes_zero_included() -> None:
    xi = np.array([-2.0, -0.2, 0.1, 3.0])
    np.testing.assert_array_equal(saturate(xi, 0.0, 0.5), [0.0, 0.0, 0.1, 0.5])
    np.testing.assert_array_equal(saturate(xi, 0.5, 0.0), [-0.5, -0.2, 0.0, 0.0])
    buf = np.empty(4)
    assert saturate(xi, 0.5, 0.7, out=buf) is buf
    np.testing.assert_array_equal(buf, [-0.5, -0.2, 0.1, 0.7])
    for lo, hi in ((-0.1, 1.0), (1.0, -0.1)):
        with pytest.raises(ValueError, match=r"^xi_min and xi_max are magnitudes \(>= 0\)$"):
            saturate(xi, lo, hi)


def test_dirty_derivative_starts_at_zero_from_any_first_sample() -> None:
    """(3.17)-(3.18): eta starts at the first sample, so zeta(t0) = 0, also after reset()."""
    with pytest.raises(ValueError, match=r"^epsilon must be > 0$"):
        DirtyDerivative(1, 0.0)
    f = DirtyDerivative(2, 0.1)
    np.testing.assert_array_equal(f.update(np.array([3.0, -1.0])), [0.0, 0.0])
    np.testing.assert_allclose(f.update(np.array([3.5, -1.0])), [5.0, 0.0])  # (e - eta) / eps
    f.advance(0.05)  # eta += dt zeta
    np.testing.assert_allclose(f.eta, [3.25, -1.0])
    f.advance(1.0)  # dt > eps: the step is eps, eta reaches e
    np.testing.assert_allclose(f.eta, [3.75, -1.0])
    f.reset()
    np.testing.assert_array_equal(f.eta, [0.0, 0.0])
    np.testing.assert_array_equal(f.zeta, [0.0, 0.0])
    np.testing.assert_array_equal(f.update(np.array([7.0, 8.0])), [0.0, 0.0])


def test_network_dimensions_initial_weights_and_reset() -> None:
    for dims in ((0, 2, 2), (2, 0, 2), (2, 2, 0)):
        with pytest.raises(ValueError, match=r"^network dimensions must be >= 1$"):
            TwoLayerNetwork(*dims)
    W0, V0 = np.arange(6.0).reshape(3, 2), -np.arange(12.0).reshape(4, 3)
    net = TwoLayerNetwork(4, 3, 2, W0=W0, V0=V0)
    np.testing.assert_array_equal(net.W, W0)
    np.testing.assert_array_equal(net.V, V0)
    x = np.array([1.0, 0.1, -0.2, 0.3])
    np.testing.assert_allclose(net.output(x), W0.T @ (1 / (1 + np.exp(-(V0.T @ x)))))
    net.integrate(np.array([0.3, -0.4]), 0.01)
    assert not np.array_equal(net.W, W0)
    net.reset()  # back to W0, V0, not to zero
    np.testing.assert_array_equal(net.W, W0)
    np.testing.assert_array_equal(net.V, V0)
    np.testing.assert_array_equal(net.x, np.zeros(4))
    np.testing.assert_array_equal(net.sigma, np.full(3, 0.5))
    np.testing.assert_array_equal(net.f_hat, np.zeros(2))


def test_sigma_prime_is_the_derivative_of_the_sigmoid_3_14() -> None:
    rng = np.random.default_rng(314)
    net = TwoLayerNetwork(3, 4, 2)
    net.V[:] = rng.normal(size=net.V.shape)
    x = rng.normal(size=3)
    net.output(x)
    omega = net.V.T @ x
    h = 1e-6
    fd = (1 / (1 + np.exp(-(omega + h))) - 1 / (1 + np.exp(-(omega - h)))) / (2 * h)
    np.testing.assert_allclose(net.sigma_prime(), fd, rtol=1e-7)


def test_weight_step_follows_every_change_of_dt_and_of_gains() -> None:
    """integrate() keeps dt-dependent constants: a new dt or new gains must be used at once."""
    rng = np.random.default_rng(316)
    g1 = NetworkGains(gamma_w=2.0, gamma_v=3.0, alpha_w=0.5, alpha_v=0.25)
    g2 = NetworkGains(gamma_w=5.0, gamma_v=1.0, alpha_w=0.1, alpha_v=0.3)
    net = TwoLayerNetwork(3, 4, 2, g1)
    net.W[:] = rng.normal(size=net.W.shape)
    net.V[:] = 0.3 * rng.normal(size=net.V.shape)
    x, s = rng.normal(size=3), np.array([0.2, -0.1])
    for dt, g in ((0.01, g1), (0.03, g1), (0.03, g2), (0.01, g2)):
        net.gains = g
        net.output(x)
        W, V, sig = net.W.copy(), net.V.copy(), net.sigma.copy()
        net.integrate(s, dt)
        w_dot = -g.alpha_w * W + g.gamma_w * np.outer(sig, s)  # (3.15)
        v_dot = -g.alpha_v * V + g.gamma_v * np.outer(x, sig * (1 - sig) * (W @ s))  # (3.16)
        np.testing.assert_allclose(net.W, W + dt * w_dot, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(net.V, V + dt * v_dot, rtol=1e-12, atol=1e-14)


def test_reset_state_is_zero_and_integrate_before_compute_changes_nothing() -> None:
    """After reset() every published signal is 0 and the integrals hold until the first
    compute(): no sample, nothing to integrate (M_e, M_u (3.19)-(3.20) included)."""
    g = gains()
    c = NnRiseController(3, g)
    rng = np.random.default_rng(320)
    qd, q, q_dot = sample(rng)
    c.compute(qd, q, q_dot, g)
    c.integrate(0.01, g)
    c.reset()
    for name in ("e1", "e2", "e2_0", "u", "learn", "zeta", "eta", "int_f", "int_r"):
        assert getattr(c, name) == [0.0] * 9, name
    assert not c.f_hat.any() and c.M_e == 0.0 and c.M_u == 0.0
    c.net.W[:] = 1.0  # weights that the leakage (3.15) would shrink if the network ran
    c.integrate(0.01, g)
    assert c.M_e == 0.0 and c.M_u == 0.0
    for name in ("int_f", "int_r", "eta"):
        assert getattr(c, name) == [0.0] * 9, name
    np.testing.assert_array_equal(c.net.W, np.ones_like(c.net.W))

"""The chapter 3 network core against its equations (3.10)-(3.18)."""

from __future__ import annotations

import numpy as np
import pytest

from control_core.neural_network import (
    DirtyDerivative,
    NetworkGains,
    TwoLayerNetwork,
    saturate,
    sigmoid,
    sigmoid_gradient,
)


def _random_net(rng, n_in=7, n_h=5, n_out=3, gains=None) -> TwoLayerNetwork:
    net = TwoLayerNetwork(n_in, n_h, n_out, gains)
    net.W[:] = rng.normal(size=net.W.shape)
    net.V[:] = 0.3 * rng.normal(size=net.V.shape)
    return net


def test_output_is_3_10_and_weights_start_at_zero():
    rng = np.random.default_rng(1)
    net = TwoLayerNetwork(37, 15, 9)
    assert net.W.shape == (15, 9) and net.V.shape == (37, 15)
    assert not net.W.any() and not net.V.any()
    x = rng.normal(size=37)
    np.testing.assert_array_equal(net.output(x), np.zeros(9))
    net = _random_net(rng)
    x = rng.normal(size=7)
    expected = net.W.T @ (1.0 / (1.0 + np.exp(-(net.V.T @ x))))
    np.testing.assert_allclose(net.output(x), expected, rtol=1e-12, atol=1e-15)


def test_sigmoid_and_its_gradient_3_14_match_finite_differences():
    w = np.linspace(-6, 6, 13)
    s = sigmoid(w)
    h = 1e-6
    fd = (sigmoid(w + h) - sigmoid(w - h)) / (2 * h)
    np.testing.assert_allclose(np.diag(sigmoid_gradient(s)), fd, rtol=1e-6, atol=1e-10)
    # Off-diagonal terms vanish: (3.14) is diagonal.
    g = sigmoid_gradient(s)
    assert np.all(g[~np.eye(13, dtype=bool)] == 0.0)
    assert np.all(np.isfinite(sigmoid(np.array([-1e4, 1e4]))))


def test_weight_laws_are_3_15_and_3_16():
    rng = np.random.default_rng(2)
    gains = NetworkGains(gamma_w=3.0, gamma_v=7.0, alpha_w=0.1, alpha_v=0.2)
    net = _random_net(rng, gains=gains)
    x, s = rng.normal(size=7), rng.normal(size=3)
    net.output(x)
    sig = 1.0 / (1.0 + np.exp(-(net.V.T @ x)))
    dsig = np.diag(sig) @ (np.eye(5) - np.diag(sig))
    w_dot = -0.1 * net.W + 3.0 * np.outer(sig, s)
    v_dot = -0.2 * net.V + 7.0 * np.outer(x, dsig @ net.W @ s)
    dW, dV = net.rates(s)
    np.testing.assert_allclose(dW, w_dot, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(dV, v_dot, rtol=1e-12, atol=1e-14)
    W, V = net.W.copy(), net.V.copy()
    net.integrate(s, 0.01)
    np.testing.assert_allclose(net.W, W + 0.01 * w_dot, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(net.V, V + 0.01 * v_dot, rtol=1e-12, atol=1e-14)


def test_v_law_is_gradient_descent_direction_of_the_output():
    """(3.16): the V_hat rate is gamma_2 times d(s^T f_hat)/dV_hat (the back-propagated error)."""
    rng = np.random.default_rng(3)
    net = _random_net(rng, gains=NetworkGains(gamma_w=1.0, gamma_v=1.0, alpha_w=0, alpha_v=0))
    x, s = rng.normal(size=7), rng.normal(size=3)
    net.output(x)
    _, dV = net.rates(s)
    dV = dV.copy()
    grad = np.zeros_like(net.V)
    h = 1e-6
    for i in range(net.V.shape[0]):
        for j in range(net.V.shape[1]):
            V0 = net.V[i, j]
            net.V[i, j] = V0 + h
            fp = s @ net.output(x)
            net.V[i, j] = V0 - h
            fm = s @ net.output(x)
            net.V[i, j] = V0
            grad[i, j] = (fp - fm) / (2 * h)
    np.testing.assert_allclose(dV, grad, rtol=1e-6, atol=1e-9)


def test_saturation_is_a_clamp():
    xi = np.array([-5.0, -0.5, 0.0, 0.3, 4.0])
    np.testing.assert_array_equal(saturate(xi, 1.0, 2.0), [-1.0, -0.5, 0.0, 0.3, 2.0])
    with pytest.raises(ValueError):
        saturate(xi, -1.0, 1.0)


def test_dirty_derivative_approximates_the_derivative():
    eps, dt = 0.01, 0.002
    f = DirtyDerivative(1, eps)
    t = np.arange(0, 2.0, dt)
    z = np.empty_like(t)
    for k, tk in enumerate(t):
        z[k] = f.update(np.array([np.sin(2 * tk)]))[0]
        f.advance(dt)
    assert z[0] == 0.0
    late = t > 0.2
    # A first-order filter of the derivative: lag eps, gain 1 at low frequency.
    np.testing.assert_allclose(z[late], 2 * np.cos(2 * (t[late] - eps)), atol=0.02)


def test_weights_stay_bounded_with_leakage_and_bounded_error():
    rng = np.random.default_rng(4)
    net = TwoLayerNetwork(5, 4, 2, NetworkGains(gamma_w=10, gamma_v=500, alpha_w=0.5, alpha_v=0.5))
    norms = []
    for k in range(20000):
        x = np.array([1.0, *np.sin(0.01 * k + np.arange(4))])
        net.output(x)
        net.integrate(saturate(rng.normal(size=2), 1.0, 1.0), 0.002)
        if k % 1000 == 0:
            norms.append(net.weight_norms())
    n = np.array(norms)
    assert np.all(np.isfinite(n))
    # sat() bounds the forcing, the leakage bounds the response: the norms level off.
    assert n[-5:, 0].max() < 1.5 * n[5:15, 0].max() + 1.0
    net.reset()
    assert not net.W.any() and not net.V.any()


def test_from_zero_weights_the_output_rate_is_gamma_1_n_hidden_over_4_times_the_error():
    """(3.15) with V_hat = 0: sigma = 1/2, so d/dt f_hat = gamma_1 (sigma . sigma) s = gamma_1
    n_hidden / 4 s and V_hat stays 0 while W_hat was 0 (3.16). With f_hat integrated in u (3.9),
    the network starts as a double integral of sat(e_2 + zeta) of gain gamma_1 n_hidden / 4
    (37.5 psi/s^2 per cm/s for chapter 3's 15 neurons, gamma_1 = 10): see octarm_control/README."""
    net = TwoLayerNetwork(37, 15, 9, NetworkGains(alpha_w=0.0, alpha_v=0.0))
    x = np.r_[1.0, np.linspace(-1.0, 1.0, 36)]
    s = np.linspace(-0.05, 0.05, 9)
    dt = 1e-3
    f0 = net.output(x).copy()
    net.integrate(s, dt)
    assert not net.V.any()
    rate = (net.output(x) - f0) / dt
    np.testing.assert_allclose(rate, 10.0 * 15 / 4.0 * s, rtol=1e-12, atol=1e-15)


def test_from_zero_weights_the_hidden_neurons_stay_identical_one_neuron_network():
    """(3.15)-(3.16) from W_hat = V_hat = 0 (the experiment's start) treat every hidden neuron
    alike: each neuron's rates depend on its own weights only, which start equal, so the neurons
    stay identical for ever. The n-neuron network then is one neuron with output weight n w,
    i.e. a 1-neuron network with gamma_1 n and gamma_2 / n (f = n w sigma(v.x);
    d(n w)/dt = n gamma_1 sigma s; dv/dt = gamma_2 x sigma (1 - sigma) ((n w) . s) / n).
    So chapter 3's 5 -> 15 neurons tripled gamma_1 and divided gamma_2 by 3
    (octarm_control/README)."""
    rng = np.random.default_rng(4)
    n = 15
    gains = NetworkGains(gamma_w=10.0, gamma_v=500.0, alpha_w=0.001, alpha_v=0.001)
    big = TwoLayerNetwork(37, n, 9, gains)
    one = TwoLayerNetwork(
        37, 1, 9, NetworkGains(gamma_w=10.0 * n, gamma_v=500.0 / n, alpha_w=0.001, alpha_v=0.001)
    )
    for k in range(3000):
        x = np.r_[1.0, np.sin(1e-3 * k * np.arange(1, 37))]
        s = np.clip(0.05 * np.cos(2e-3 * k + np.arange(9)) + 0.01 * rng.normal(size=9), -0.05, 0.05)
        np.testing.assert_allclose(big.output(x), one.output(x), rtol=1e-9, atol=1e-12)
        big.integrate(s, 1e-3)
        one.integrate(s, 1e-3)
    assert np.linalg.norm(big.V) > 0.1  # the inner layer did learn
    # equal up to rounding (BLAS sums in blocks)
    np.testing.assert_allclose(big.W, np.broadcast_to(big.W[0], big.W.shape), rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        big.V, np.broadcast_to(big.V[:, :1], big.V.shape), rtol=0, atol=1e-12
    )


def test_from_zero_weights_scaling_the_input_by_s_is_gamma_2_times_s_squared():
    """chapter3_study searches the network's input scaling as gamma_2: from V_hat = W_hat = 0,
    the input s x with gamma_2 gives the output of the input x with gamma_2 s^2 (V_hat grows as
    s and meets s x; the leakage alpha_v V_hat is linear in V_hat), the bias input included."""
    rng = np.random.default_rng(7)
    s_in = 3.0
    base = NetworkGains(gamma_w=10.0, gamma_v=50.0, alpha_w=0.01, alpha_v=0.02)
    scaled_input = TwoLayerNetwork(37, 4, 9, base)
    scaled_gain = TwoLayerNetwork(
        37, 4, 9, NetworkGains(gamma_w=10.0, gamma_v=50.0 * s_in**2, alpha_w=0.01, alpha_v=0.02)
    )
    for k in range(2000):
        x = np.r_[1.0, np.sin(1e-3 * k * np.arange(1, 37))]
        s = np.clip(0.05 * np.cos(3e-3 * k + np.arange(9)) + 0.01 * rng.normal(size=9), -0.05, 0.05)
        np.testing.assert_allclose(
            scaled_input.output(s_in * x), scaled_gain.output(x), rtol=1e-9, atol=1e-12
        )
        scaled_input.integrate(s, 1e-3)
        scaled_gain.integrate(s, 1e-3)
    np.testing.assert_allclose(scaled_input.V, scaled_gain.V / s_in, rtol=1e-9, atol=1e-14)
    assert np.linalg.norm(scaled_gain.V) > 0.01  # the inner layer did learn

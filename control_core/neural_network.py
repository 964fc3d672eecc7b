"""Two-layer neural network with the bounded weight laws of chapter 3 (ROS-free).

Braganza (2007), chapter 3, (3.10)-(3.18); reused by chapter 4 (Remark 5) for its joint
controller, so the class is dimension-generic: n_inputs, n_hidden, n_outputs are arguments.

    f_hat = W_hat^T sigma_bar(V_hat^T x)                                        (3.10)
    sigma(s) = 1 / (1 + exp(-s)),  sigma_bar applied elementwise                (3.12)-(3.13)
    sigma_bar'(w) = diag(sigma_bar(w)) [I - diag(sigma_bar(w))]                 (3.14)
    W_hat' = -alpha_w W_hat + gamma_1 sigma_bar(V_hat^T x) sat(e)^T             (3.15)
    V_hat' = -alpha_v V_hat + gamma_2 x [sigma_bar'(V_hat^T x) W_hat sat(e)]^T  (3.16)

with e the learning error signal: e_2 + zeta in chapter 3, zeta the dirty derivative of e_2
(3.17)-(3.18), see DirtyDerivative. sat() is the clamp to [-xi_min, xi_max]
(docs/sources/dissertation_gaps.md: the middle case of the printed definition reads "or" where
"and" is meant).

Shapes: x (n_inputs,), W_hat (n_hidden, n_outputs), V_hat (n_inputs, n_hidden),
f_hat and e (n_outputs,). Units are whatever the caller's signals use (chapter 3: cm, psi, s).

Discretisation (explicit Euler, as the chapter 2 core): `output(x)` evaluates (3.10) with the
current weights and keeps sigma and x; `integrate(e, dt)` then advances the weights by dt with
the rates (3.15)-(3.16) evaluated at those same weights and inputs. All work arrays are
preallocated; `output` returns a view of an internal buffer that the next call overwrites.

W_hat^T and V_hat are stacked in one array Z = [W_hat^T; V_hat] (`W` and `V` are views of
it), so that one matrix product R^T [sigma; h] advances both weight laws: a cycle costs 16 numpy
calls whatever the layer sizes (docs/performance.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NetworkGains:
    """Gains of the weight laws (3.15)-(3.16); defaults: chapter 3's experiment values."""

    gamma_w: float = 10.0  # output-layer learning gain, gamma_1 of (3.15)
    gamma_v: float = 500.0  # input-layer learning gain, gamma_2 of (3.16)
    alpha_w: float = 0.001  # leakage ("forgetting factor") of W_hat (3.15), 1/s
    alpha_v: float = 0.001  # leakage of V_hat (3.16), 1/s

    def __post_init__(self) -> None:
        for name in ("gamma_w", "gamma_v", "alpha_w", "alpha_v"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")


def sigmoid(
    s: np.ndarray, out: np.ndarray | None = None, half: float | np.ndarray = 0.5
) -> np.ndarray:
    """(3.13) elementwise, as 1/2 + tanh(s/2)/2: the same function, no overflow for any s.
    `half`: 0.5, or an array of 0.5 shaped like s (array operands are the cheaper ones)."""
    out = np.empty_like(s, dtype=float) if out is None else out
    np.multiply(s, half, out)
    np.tanh(out, out)
    np.multiply(out, half, out)
    np.add(out, half, out)
    return out


def sigmoid_gradient(sigma: np.ndarray) -> np.ndarray:
    """(3.14) as a matrix: diag(sigma) [I - diag(sigma)], from sigma = sigma_bar(w)."""
    return np.diag(sigma * (1.0 - sigma))


def saturate(
    xi: np.ndarray, xi_min: float, xi_max: float, out: np.ndarray | None = None
) -> np.ndarray:
    """sat() of (3.15)-(3.16) (and (4.27)): elementwise clamp to [-xi_min, xi_max]."""
    if xi_min < 0.0 or xi_max < 0.0:
        raise ValueError("xi_min and xi_max are magnitudes (>= 0)")
    return np.clip(xi, -xi_min, xi_max, out=out)


class DirtyDerivative:
    """zeta ~ d/dt e of (3.17)-(3.18): zeta = (e - eta) / eps, eta' = (e - eta) / eps.

    A first-order filter of bandwidth 1/eps applied to the derivative (transfer function
    s / (eps s + 1)). eta starts at the first sample, so zeta(t0) = 0. Euler-discretised like
    the rest of the controller: update(e) returns zeta at this sample, advance(dt) moves eta.
    The Euler step is clamped to dt <= eps so that eta never overshoots e.
    """

    def __init__(self, n: int, epsilon: float) -> None:
        if epsilon <= 0.0:
            raise ValueError("epsilon must be > 0")
        self.epsilon = epsilon
        self.eta = np.zeros(n)
        self.zeta = np.zeros(n)
        self._started = False

    def reset(self) -> None:
        self.eta[:] = 0.0
        self.zeta[:] = 0.0
        self._started = False

    def update(self, e: np.ndarray) -> np.ndarray:
        """zeta (3.17) for the current sample e; the returned buffer is reused."""
        if not self._started:
            self.eta[:] = e
            self._started = True
        np.subtract(e, self.eta, out=self.zeta)
        self.zeta /= self.epsilon
        return self.zeta

    def advance(self, dt: float) -> None:
        """eta(t + dt) = eta + dt * eta' (3.18), with eta' = zeta from the last update()."""
        h = min(dt, self.epsilon)
        self.eta += h * self.zeta


class TwoLayerNetwork:
    """f_hat = W_hat^T sigma_bar(V_hat^T x) with the weight laws (3.15)-(3.16).

    Args:
        n_inputs: length of x (chapter 3: 37 = 1 + 4 x 9, (3.11); include the bias 1 in x).
        n_hidden: hidden neurons (chapter 3: 15).
        n_outputs: length of f_hat (chapter 3: 9).
        gains: NetworkGains (defaults: chapter 3's).
        W0, V0: initial weights (default zero, as in the experiment).

    The weights live in one array Z = [W_hat^T; V_hat], (n_outputs + n_inputs, n_hidden); `W`
    and `V` are views of it. Every numpy call takes arrays (constants included): a Python float
    operand costs more than the arithmetic at these sizes.
    """

    def __init__(
        self,
        n_inputs: int,
        n_hidden: int,
        n_outputs: int,
        gains: NetworkGains | None = None,
        W0: np.ndarray | None = None,
        V0: np.ndarray | None = None,
    ) -> None:
        if min(n_inputs, n_hidden, n_outputs) < 1:
            raise ValueError("network dimensions must be >= 1")
        self.n_inputs, self.n_hidden, self.n_outputs = n_inputs, n_hidden, n_outputs
        self.gains = gains or NetworkGains()
        n_z = n_outputs + n_inputs
        self._Z = np.zeros((n_z, n_hidden))  # [W_hat^T; V_hat]
        self._Wt = self._Z[:n_outputs]  # W_hat^T, contiguous
        self.W = self._Wt.T  # (n_hidden, n_outputs)
        self.V = self._Z[n_outputs:]  # (n_inputs, n_hidden), contiguous
        self._W0 = None if W0 is None else np.array(W0, dtype=float)
        self._V0 = None if V0 is None else np.array(V0, dtype=float)
        self.x = np.zeros(n_inputs)  # input of the last output()
        self.omega = np.zeros(n_hidden)  # V_hat^T x
        self._L = np.zeros((2, n_hidden))  # rows sigma and h of the weight step
        self.sigma = self._L[0]  # sigma_bar(V_hat^T x)
        self._h = self._L[1]  # diag(sigma_bar') W_hat s, the back-propagated error
        self._sp = np.zeros(n_hidden)
        self._half = np.full(n_hidden, 0.5)
        self._one = np.ones(n_hidden)
        self.f_hat = np.zeros(n_outputs)
        # R = [dt gamma_1 s^T, 0; 0, dt gamma_2 x^T]: the off-diagonal blocks stay zero.
        self._R = np.zeros((2, n_z))
        self._step = np.zeros_like(self._Z)
        self._decay = np.ones((n_z, 1))  # 1 - dt alpha_w for the rows of W^T, alpha_v for V
        self._rate = np.zeros(n_z)  # dt gamma_1 (n_outputs), then dt gamma_2 (n_inputs)
        self._s = np.zeros(n_outputs)  # s of the last integrate()
        self._constants_dt, self._constants_gains = 0.0, None  # what _decay, _rate were made for
        self.reset()

    def reset(self) -> None:
        """Weights back to their initial values (zero unless W0, V0 were given)."""
        if self._W0 is None:
            self.W[:] = 0.0
        else:
            self.W[:] = self._W0
        if self._V0 is None:
            self.V[:] = 0.0
        else:
            self.V[:] = self._V0
        self.x[:] = 0.0
        self.sigma[:] = 0.5
        self.f_hat[:] = 0.0

    def output(self, x: np.ndarray) -> np.ndarray:
        """f_hat (3.10) for input x with the current weights; keeps x and sigma for integrate().

        `x` may be `self.x` itself, filled in place by the caller (no copy then).
        """
        if x is not self.x:
            self.x[:] = x
        np.dot(self.x, self.V, self.omega)  # V_hat^T x
        sigmoid(self.omega, self.sigma, self._half)  # (3.12)-(3.13)
        np.dot(self._Wt, self.sigma, self.f_hat)  # W_hat^T sigma
        return self.f_hat

    def sigma_prime(self) -> np.ndarray:
        """Diagonal of sigma_bar'(V_hat^T x) (3.14) at the last output()."""
        return self.sigma * (1.0 - self.sigma)

    def rates(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W_hat', V_hat') of (3.15)-(3.16) for the already saturated error s = sat(e).

        Evaluated at the weights and the input of the last output(); new arrays (not the hot
        path: integrate() applies the same rates in place).
        """
        g = self.gains
        self._hidden_error(s)
        w_dot = g.gamma_w * np.outer(self.sigma, s) - g.alpha_w * self.W  # (3.15)
        v_dot = g.gamma_v * np.outer(self.x, self._h) - g.alpha_v * self.V  # (3.16)
        return w_dot, v_dot

    def _hidden_error(self, s: np.ndarray) -> None:
        """h = diag(sigma (1 - sigma)) W_hat s, (n_hidden,): (3.14) is diagonal."""
        np.dot(s, self._Wt, self._h)
        np.subtract(self._one, self.sigma, self._sp)
        np.multiply(self._sp, self.sigma, self._sp)
        np.multiply(self._h, self._sp, self._h)

    def integrate(self, s: np.ndarray, dt: float) -> None:
        """Advance the weights by dt (explicit Euler) with the rates for s = sat(e).

        W <- (1 - dt alpha_w) W + dt gamma_1 sigma s^T, V <- (1 - dt alpha_v) V + dt gamma_2 x h^T,
        h from W before the step. In Z = [W^T; V]: Z <- diag(decay) Z + R^T [sigma; h].
        """
        g, n = self.gains, self.n_outputs
        if dt != self._constants_dt or g is not self._constants_gains:
            self._decay[:n] = 1.0 - dt * g.alpha_w
            self._decay[n:] = 1.0 - dt * g.alpha_v
            self._rate[:n] = dt * g.gamma_w
            self._rate[n:] = dt * g.gamma_v
            self._constants_dt, self._constants_gains = dt, g
        self._s[:] = s
        self._hidden_error(self._s)  # from W before its update
        R = self._R
        np.multiply(self._s, self._rate[:n], R[0, :n])
        np.multiply(self.x, self._rate[n:], R[1, n:])
        np.multiply(self._Z, self._decay, self._Z)  # the leakage of (3.15)-(3.16)
        np.dot(R.T, self._L, self._step)  # [(dt g1 s) sigma^T; (dt g2 x) h^T]
        np.add(self._Z, self._step, self._Z)

    def weight_norms(self) -> tuple[float, float]:
        """Frobenius norms (||W_hat||, ||V_hat||)."""
        return math.sqrt(np.vdot(self._Wt, self._Wt)), math.sqrt(np.vdot(self.V, self.V))

"""Two-layer neural network with the bounded weight laws of chapter 3 (ROS-free).

Braganza (2007), chapter 3, (3.10)-(3.18); reused by chapter 4 (Remark 5) for its joint
controller, so the class is dimension-generic: n_inputs, n_hidden, n_outputs are arguments.

    f_hat = W_hat^T sigma_bar(V_hat^T x)                                        (3.10)
    sigma(s) = 1 / (1 + exp(-s)),  sigma_bar applied elementwise                (3.12)-(3.13)
    sigma_bar'(w) = diag(sigma_bar(w)) [I - diag(sigma_bar(w))]                 (3.14)
    W_hat' = -alpha_w W_hat + gamma_1 sigma_bar(V_hat^T x) sat(e)^T             (3.15)
    V_hat' = -alpha_v V_hat + gamma_2 x [sigma_bar'(V_hat^T x) W_hat sat(e)]^T  (3.16)

with e the learning error signal: e_2 + zeta in chapter 3, zeta the dirty derivative of e_2
(3.17)-(3.18), see DirtyDerivative. sat() is the clamp to [-xi_min, xi_max] (NOTES.md: the
middle case of the printed definition reads "or" where "and" is meant).

Shapes: x (n_inputs,), W_hat (n_hidden, n_outputs), V_hat (n_inputs, n_hidden),
f_hat and e (n_outputs,). Units are whatever the caller's signals use (chapter 3: cm, psi, s).

Discretisation (explicit Euler, as the chapter 2 core): `output(x)` evaluates (3.10) with the
current weights and keeps sigma and x; `integrate(e, dt)` then advances the weights by dt with
the rates (3.15)-(3.16) evaluated at those same weights and inputs. All work arrays are
preallocated; `output` returns a view of an internal buffer that the next call overwrites.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NetworkGains:
    """Gains of the weight laws (3.15)-(3.16); defaults: chapter 3's experiment values."""

    gamma_1: float = 10.0  # output-layer learning gain (3.15)
    gamma_2: float = 500.0  # input-layer learning gain (3.16)
    alpha_w: float = 0.001  # leakage ("forgetting factor") of W_hat (3.15), 1/s
    alpha_v: float = 0.001  # leakage of V_hat (3.16), 1/s

    def __post_init__(self) -> None:
        for name in ("gamma_1", "gamma_2", "alpha_w", "alpha_v"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")


def sigmoid(s: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """(3.13) elementwise, numerically safe for large |s| (no overflow warning)."""
    out = np.empty_like(s, dtype=float) if out is None else out
    np.maximum(s, -500.0, out=out)
    np.minimum(out, 500.0, out=out)
    np.negative(out, out=out)
    np.exp(out, out=out)
    out += 1.0
    np.reciprocal(out, out=out)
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
        self.W = np.zeros((n_hidden, n_outputs))
        self.V = np.zeros((n_inputs, n_hidden))
        self._W0 = None if W0 is None else np.array(W0, dtype=float)
        self._V0 = None if V0 is None else np.array(V0, dtype=float)
        self.x = np.zeros(n_inputs)  # input of the last output()
        self.omega = np.zeros(n_hidden)  # V_hat^T x
        self.sigma = np.zeros(n_hidden)  # sigma_bar(V_hat^T x)
        self.f_hat = np.zeros(n_outputs)
        self._h = np.zeros(n_hidden)
        self._dW = np.zeros((n_hidden, n_outputs))
        self._dV = np.zeros((n_inputs, n_hidden))
        self._tmpW = np.zeros((n_hidden, n_outputs))
        self._tmpV = np.zeros((n_inputs, n_hidden))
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
        """f_hat (3.10) for input x with the current weights; keeps x and sigma for integrate()."""
        self.x[:] = x
        np.dot(self.x, self.V, out=self.omega)  # V_hat^T x
        sigmoid(self.omega, out=self.sigma)  # (3.12)-(3.13)
        np.dot(self.sigma, self.W, out=self.f_hat)  # W_hat^T sigma
        return self.f_hat

    def sigma_prime(self) -> np.ndarray:
        """Diagonal of sigma_bar'(V_hat^T x) (3.14) at the last output()."""
        return self.sigma * (1.0 - self.sigma)

    def rates(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W_hat', V_hat') of (3.15)-(3.16) for the already saturated error s = sat(e).

        Evaluated at the weights and the input of the last output(). Returns internal buffers.
        """
        g = self.gains
        self._hidden_error(s)
        np.outer(self.sigma, s, out=self._dW)  # (3.15)
        self._dW *= g.gamma_1
        np.multiply(self.W, g.alpha_w, out=self._tmpW)
        self._dW -= self._tmpW
        np.outer(self.x, self._h, out=self._dV)  # (3.16)
        self._dV *= g.gamma_2
        np.multiply(self.V, g.alpha_v, out=self._tmpV)
        self._dV -= self._tmpV
        return self._dW, self._dV

    def _hidden_error(self, s: np.ndarray) -> None:
        """h = diag(sigma (1 - sigma)) W_hat s, (n_hidden,): (3.14) is diagonal."""
        np.dot(self.W, s, out=self._h)
        self._h *= self.sigma
        self._h *= 1.0 - self.sigma

    def integrate(self, s: np.ndarray, dt: float) -> None:
        """Advance the weights by dt (explicit Euler) with the rates for s = sat(e).

        W <- (1 - dt alpha_w) W + dt gamma_1 sigma s^T, V <- (1 - dt alpha_v) V + dt gamma_2 x h^T,
        h from the weights before the step: W + dt W_dot with the rates of rates().
        """
        g = self.gains
        self._hidden_error(s)  # from W before its update
        np.outer(self.sigma, s, out=self._dW)
        self._dW *= dt * g.gamma_1
        self.W *= 1.0 - dt * g.alpha_w
        self.W += self._dW
        np.outer(self.x, self._h, out=self._dV)
        self._dV *= dt * g.gamma_2
        self.V *= 1.0 - dt * g.alpha_v
        self.V += self._dV

    def weight_norms(self) -> tuple[float, float]:
        """Frobenius norms (||W_hat||, ||V_hat||)."""
        return float(np.sqrt(np.vdot(self.W, self.W))), float(np.sqrt(np.vdot(self.V, self.V)))

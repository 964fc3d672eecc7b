"""Variable-structure velocity observer for the actuator lengths (no ROS, no model).

The rig estimated the actuator velocities "with a variable structure velocity observer"
(dissertation, chapter 3, "OCTARM Control System": the string encoders' resolution is too low
for differencing). The dissertation cites it as its [40], but its reference [40] is Xian,
Dawson, de Queiroz and Chen, IEEE TAC 49(7), 2004 (the continuous RISE law of (3.9)); the
observer is that of B. Xian, M. S. de Queiroz, D. M. Dawson and M. L. McIntyre, "A
discontinuous output feedback controller and velocity observer for nonlinear mechanical
systems", Automatica 40(4), 2004. (The paper's text was not at hand here: the two lines below
are its observer as commonly restated; check them against the paper before relying on them.)
Per channel, with the observation error q_tilde = q - q_hat,

    d/dt q_hat = p + K0 q_tilde                                  (observer, first line)
    d/dt p     = K1 sgn(q_tilde) + K2 q_tilde                     (observer, second line)

and the velocity estimate is d/dt q_hat = p + K0 q_tilde. In continuous time the estimate
converges to dq/dt when K1 is large enough against bounds on the signal's higher derivatives
(the paper's gain condition); K0 and K2 set the linear part of the error dynamics,
q_tilde'' + K0 q_tilde' + K2 q_tilde = q'' - K1 sgn(q_tilde) (differentiate the first line and
insert the second). The error equation is stated here from the two lines above, not quoted.

Discretisation at the control rate (dt between samples, 2 ms at 500 Hz), explicit (forward)
Euler with the sample q_k held over the period:

    q_tilde_k = q_k - q_hat_k
    v_k       = p_k + K0 q_tilde_k           (the estimate returned at sample k)
    q_hat_k+1 = q_hat_k + dt v_k
    p_k+1     = p_k + dt (K1 sgn(q_tilde_k) + K2 q_tilde_k)

The first sample initialises q_hat = q_0, p = 0 and returns v = 0 (as the filtered difference
does). Linear part (K1 = 0, constant q): (q_tilde, p) has the characteristic polynomial
z^2 - (2 - dt K0) z + 1 - dt K0 + dt^2 K2, inside the unit circle (Jury) when dt K0 < 2 and
dt K2 < K0; the defaults (dt K0 = 0.12, dt K2 = 1.8 < 60) are far inside.
Units: q in cm (the rig's unit), v in cm/s, K0 1/s, K1 cm/s^2, K2 1/s^2.
"""

from __future__ import annotations

from collections.abc import Sequence

from rig_common.core.inputs import float_list


def sgn(x: float) -> float:
    """The signum of the observer's second line (sgn(0) = 0)."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


class VelocityObserver:
    """The observer above for n channels with common gains, as per-element floats (nine
    lengths; FilteredDifference's interface: update(q, dt) -> velocity, reset())."""

    def __init__(self, n: int, k0: float, k1: float, k2: float) -> None:
        self.n = n
        self.set_gains(k0, k1, k2)
        self.q_hat = [0.0] * n
        self.p = [0.0] * n
        self.velocity = [0.0] * n
        self._started = False

    def set_gains(self, k0: float, k1: float, k2: float) -> None:
        if k0 <= 0.0 or k1 < 0.0 or k2 <= 0.0:
            raise ValueError("need K0 > 0, K1 >= 0, K2 > 0")
        self.k0, self.k1, self.k2 = float(k0), float(k1), float(k2)

    def reset(self) -> None:
        self._started = False
        self.q_hat = [0.0] * self.n
        self.p = [0.0] * self.n
        self.velocity = [0.0] * self.n

    def update(self, q: Sequence[float], dt: float) -> list[float]:
        """Feed q sampled dt after the previous sample; returns the (reused) velocity list."""
        q = float_list(q)
        if len(q) != self.n:
            raise ValueError(f"expected {self.n} values, got {len(q)}")
        q_hat, p, v = self.q_hat, self.p, self.velocity
        if not self._started:
            for i in range(self.n):
                q_hat[i], p[i], v[i] = q[i], 0.0, 0.0
            self._started = True
            return v
        if dt <= 0.0:
            return v
        k0, k1, k2 = self.k0, self.k1, self.k2
        for i in range(self.n):
            e = q[i] - q_hat[i]  # q_tilde_k
            # The sample's estimate, then the Euler step of both lines over the period.
            v[i] = p[i] + k0 * e
            q_hat[i] += dt * v[i]
            p[i] += dt * (k1 * sgn(e) + k2 * e)
        return v

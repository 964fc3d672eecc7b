"""PyBullet simulation of the OCTARM VI continuum arm (no ROS, no controller).

Nine pressure commands in (psi), nine actuator lengths out (m). The simulator only simulates.

Pseudo-rigid-body chain (facts/octarm.md): each of the three sections is `segments` rigid
segments; each segment has two revolute joints (bending about its x and y axes) and one
prismatic joint (its length, along z), in that order, with the segment's mass lumped at its
distal end. The arm hangs from its base (along the base z axis), so gravity extends the
sections and pulls bent ones back toward the vertical.

Actuator lengths from the segment geometry: for actuator i of section k at angle psi_i and
distance d_k from the backbone,
    L_i = sum_j z_j - d_k sum_j (y_j cos psi_i - x_j sin psi_i)
(z_j, x_j, y_j: prismatic and bending coordinates of the section's segments), which for equal
segments is the constant-curvature relation l_i = s (1 - kappa d cos(psi_i - phi)) with s the
section length and kappa s the total bend. The map is linear, L = A q, and the actuator forces F
act on the joints through its transpose (virtual work): Q = A^T F.

Per joint: springs and light viscous damping (the material, derived in octarm_model.derive),
plus damping of each section's segments moving against each other (internal_*_damping);
per actuator: the McKibben push P a (1 - (L/L_b)^2) and a smoothed Coulomb friction (unmodelled
by any controller). Regulators: first-order lag to the command clamped to 0..130 psi, solved
exactly over each sub-step (the force uses the mean pressure over it). Encoders: lengths
quantised to encoder_resolution.

Integration. PyBullet advances the chain by semi-implicit Euler with the generalised forces
given to it. The elastic forces are handed over as they are; the dissipative ones (viscous
damping, and the friction, whose tanh has a slope of up to 400 N s/m per actuator at 5 mm/s)
are integrated linearly implicitly: step() solves (M - h J) dv = h (f - b) with PyBullet's
own mass matrix M and bias forces b and hands over f + J dv (J = df/dv), so that PyBullet's
step lands on the backward-Euler velocity. The explicit version chattered at 250 Hz at one
step per 2 ms and its closed-loop results depended on the step size; now fixed-gain closed
loops agree for 1, 2, 4 and 8 sub-steps (octarm_control.chapter3_diagnose substeps).
Gravity is set along +z of the world with the base unrotated (the arm hangs along base +z):
PyBullet's inverse dynamics ignores a rotated base.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pybullet as p

from sim_bridge.direct_client import DirectClient
from sim_bridge.octarm_model import (
    ACTUATOR_ANGLES,
    ACTUATOR_NAMES,
    GRAVITY,
    N_ACTUATORS,
    P_MAX_PSI,
    PSI,
    OctarmParameters,
    derive,
)


class OctarmSim:
    """The OCTARM in its own PyBullet DIRECT client.

    Args:
        dt: time of one step() (s); the physics runs `substeps` steps of dt / substeps in it.
        params: OctarmParameters (the README's values by default).
        substeps: physics steps per step() (forces recomputed at each).
        gravity: m/s^2 along the world -z.
    """

    def __init__(
        self,
        dt: float = 0.002,
        params: OctarmParameters | None = None,
        substeps: int = 1,
        gravity: float = GRAVITY,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be positive, got {dt!r}")
        if substeps < 1:
            raise ValueError("substeps must be >= 1")
        self.params = params or OctarmParameters()
        self.model = derive(self.params)
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps
        self.step_count = 0
        self.actuator_names = ACTUATOR_NAMES
        n = self.params.segments
        self.n_joints = 9 * n
        self._build_maps()
        self._client = DirectClient()
        self._state: tuple[np.ndarray, np.ndarray] | None = None  # see _q_qd
        try:
            self._load(gravity)
        except Exception:
            self.close()
            raise
        self.pressure_psi = np.zeros(N_ACTUATORS)  # regulator outputs
        self.force = np.zeros(N_ACTUATORS)
        tau = self.params.regulator_time_constant
        self._decay = math.exp(-self.h / tau)
        self._mean_factor = (1.0 - self._decay) * tau / self.h
        self.reset()

    # --- construction -------------------------------------------------------------------
    def _build_maps(self) -> None:
        """A (9, 3 n 3): actuator lengths from joint coordinates; per-joint spring data."""
        n, mdl = self.params.segments, self.model
        A = np.zeros((N_ACTUATORS, self.n_joints))
        k = np.zeros(self.n_joints)
        c = np.zeros(self.n_joints)
        q_rest = np.zeros(self.n_joints)
        for s in range(3):
            d = self.params.radius[s]
            for j in range(n):
                base = 3 * (s * n + j)
                ix, iy, iz = base, base + 1, base + 2
                for i in range(3):
                    row = 3 * s + i
                    A[row, iz] = 1.0
                    A[row, iy] = -d * math.cos(ACTUATOR_ANGLES[i])
                    A[row, ix] = d * math.sin(ACTUATOR_ANGLES[i])
                k[[ix, iy]] = mdl.k_bending[s]
                c[[ix, iy]] = mdl.c_bending[s]
                k[iz] = mdl.k_prismatic[s]
                c[iz] = mdl.c_prismatic[s]
                q_rest[iz] = mdl.rest_length[s] / n
        # Internal damping: per section and coordinate (x, y, z), c_int (I - 1 1^T / n) on the
        # segments' rates (zero on the section's mean rate, the constant-curvature motion).
        C = np.diag(c)
        if n > 1:
            dev = np.eye(n) - np.full((n, n), 1.0 / n)
            for s in range(3):
                ca = self.params.internal_axial_damping[s]
                cb = self.params.internal_bending_damping[s]
                for axis, ci in ((0, cb), (1, cb), (2, ca)):
                    idx = [3 * (s * n + j) + axis for j in range(n)]
                    C[np.ix_(idx, idx)] += ci * dev
        self.A = A
        self.AT = np.ascontiguousarray(A.T)
        self._k, self._c, self._q_rest = k, c, q_rest
        self._C = C
        self._friction = np.repeat(np.asarray(self.params.coulomb_friction, dtype=float), 3)
        self._v_s = self.params.friction_velocity
        self._zero = [0.0] * self.n_joints

    def _load(self, gravity: float) -> None:
        c, n, prm = self._client, self.params.segments, self.params
        # The arm hangs along its base's z axis: gravity is given along +z of the world, with
        # the base unrotated (same physics as a base turned upside down under -z gravity, and
        # PyBullet's inverse dynamics, used in step(), ignores the base's orientation).
        c.setGravity(0.0, 0.0, gravity)
        c.setTimeStep(self.h)
        c.setPhysicsEngineParameter(numSubSteps=0, deterministicOverlappingPairs=1)
        masses, types, axes, inertias = [], [], [], []
        for s in range(3):
            m = self.model.segment_mass[s]
            r = prm.radius[s] + 0.01
            h = 0.5 * (prm.l_min[s] + prm.l_max[s]) / n
            ixx = m * (3.0 * r * r + h * h) / 12.0
            for _ in range(n):
                masses += [1e-3, 1e-3, m]
                types += [p.JOINT_REVOLUTE, p.JOINT_REVOLUTE, p.JOINT_PRISMATIC]
                axes += [(1, 0, 0), (0, 1, 0), (0, 0, 1)]
                inertias += [(1e-6,) * 3, (1e-6,) * 3, (ixx, ixx, m * r * r / 2.0)]
        nl = len(masses)
        self._body = c.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=-1,
            basePosition=(0.0, 0.0, 1.5),
            baseOrientation=(0.0, 0.0, 0.0, 1.0),
            linkMasses=masses,
            linkCollisionShapeIndices=[-1] * nl,
            linkVisualShapeIndices=[-1] * nl,
            linkPositions=[(0.0, 0.0, 0.0)] * nl,
            linkOrientations=[(0.0, 0.0, 0.0, 1.0)] * nl,
            linkInertialFramePositions=[(0.0, 0.0, 0.0)] * nl,
            linkInertialFrameOrientations=[(0.0, 0.0, 0.0, 1.0)] * nl,
            linkParentIndices=list(range(nl)),
            linkJointTypes=types,
            linkJointAxis=axes,
        )
        self._joints = list(range(nl))
        for j in [-1, *self._joints]:
            c.changeDynamics(self._body, j, linearDamping=0.0, angularDamping=0.0)
        for j in self._joints:
            c.changeDynamics(self._body, j, jointDamping=0.0, localInertiaDiagonal=inertias[j])
        c.setJointMotorControlArray(self._body, self._joints, p.VELOCITY_CONTROL, forces=[0.0] * nl)

    # --- state --------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.step_count * self.dt

    def equilibrium_q(self) -> np.ndarray:
        """Joint coordinates of the straight arm hanging at rest at 0 psi."""
        n, mdl = self.params.segments, self.model
        q = np.zeros(self.n_joints)
        m = np.array(self.params.mass)
        for s in range(3):
            distal = m[s + 1 :].sum()
            for j in range(n):
                w = GRAVITY * (distal + mdl.segment_mass[s] * (n - j))
                q[3 * (s * n + j) + 2] = mdl.rest_length[s] / n + w / mdl.k_prismatic[s]
        return q

    def reset(self, q: np.ndarray | None = None) -> None:
        """Joint state q (default: hanging at rest at 0 psi), zero velocity, regulators at 0."""
        q = self.equilibrium_q() if q is None else np.asarray(q, dtype=float)
        for j, qj in zip(self._joints, q, strict=True):
            self._client.resetJointState(self._body, j, float(qj), 0.0)
        self._state = None
        self.pressure_psi[:] = 0.0
        self.force[:] = 0.0
        self.step_count = 0

    def _q_qd(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) of the current physics state, read from PyBullet once (a step and a reset
        drop it; the read is 20 us of a 28-joint chain). Internal arrays: do not modify."""
        if self._state is None:
            states = self._client.getJointStates(self._body, self._joints)
            self._state = (np.array([s[0] for s in states]), np.array([s[1] for s in states]))
        return self._state

    def step(self, command_psi: np.ndarray) -> None:
        """Regulators follow `command_psi` (9,) (clamped to 0..130 psi) for dt; physics steps.

        Damping and friction are integrated linearly implicitly (module docstring): with
        M (q) the chain's mass matrix, b the bias forces (gravity, Coriolis: PyBullet's inverse
        dynamics at zero acceleration), f (q, v) our generalised forces and J = df/dv (the
        viscous damping and the friction's slope, negative semi-definite),
            (M - h J) dv = h (f - b),
        and the force handed to PyBullet is f + J dv, so that its semi-implicit Euler step
        lands on v + dv: the backward-Euler velocity for the dissipative terms.
        """
        cmd = np.clip(np.asarray(command_psi, dtype=float), 0.0, P_MAX_PSI)
        mdl, c, h = self.model, self._client, self.h
        for _ in range(self.substeps):
            # First-order lag, solved exactly over the sub-step for the held command: the force
            # uses the pressure's mean over the sub-step, the state its value at the end.
            gap = self.pressure_psi - cmd
            p_mean = cmd + self._mean_factor * gap
            self.pressure_psi[:] = cmd + self._decay * gap
            q, qd = self._q_qd()
            ql = q.tolist()
            L = self.A @ q
            Ld = self.A @ qd
            # McKibben extensor push, per actuator; friction on the actuator's own velocity.
            # (An extensor only pushes: the shape factor is held at 0 beyond the braid length.)
            F = p_mean * PSI * mdl.a * np.maximum(1.0 - (L / mdl.L_b) ** 2, 0.0)
            th = np.tanh(Ld / self._v_s)
            F -= self._friction * th
            self.force[:] = F
            Q = self.AT @ F - self._k * (q - self._q_rest) - self._C @ qd
            # J = -C - A^T diag(friction slope) A
            slope = self._friction / self._v_s * (1.0 - th * th)
            J = -(self.AT * slope) @ self.A
            J -= self._C
            M = np.asarray(c.calculateMassMatrix(self._body, ql))
            bias = np.asarray(c.calculateInverseDynamics(self._body, ql, qd.tolist(), self._zero))
            M -= h * J
            dv = np.linalg.solve(M, h * (Q - bias))
            Q += J @ dv
            c.setJointMotorControlArray(
                self._body, self._joints, p.TORQUE_CONTROL, forces=Q.tolist()
            )
            c.stepSimulation()
            self._state = None
        self.step_count += 1

    def step_pa(self, command_pa: np.ndarray) -> None:
        """step() with the command in Pa (the ROS interface's unit)."""
        self.step(np.asarray(command_pa, dtype=float) / PSI)

    def joint_q_qd(self) -> tuple[np.ndarray, np.ndarray]:
        """The chain's joint coordinates and rates (rad, m; rad/s, m/s)."""
        q, qd = self._q_qd()
        return q.copy(), qd.copy()

    def true_lengths(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact actuator lengths (m) and rates (m/s) from the segment geometry."""
        q, qd = self._q_qd()
        return self.A @ q, self.A @ qd

    def measured_lengths(self) -> np.ndarray:
        """What the string encoders report: lengths quantised to encoder_resolution (m)."""
        L, _ = self.true_lengths()
        res = self.params.encoder_resolution
        return np.round(L / res) * res if res > 0.0 else L

    def tip_position(self) -> np.ndarray:
        """Tip (end of the last segment) in the base frame (base z along the arm at rest)."""
        c = self._client
        state = c.getLinkState(self._body, self._joints[-1], computeForwardKinematics=True)
        base_p, base_q = c.getBasePositionAndOrientation(self._body)
        inv_p, inv_q = c.invertTransform(base_p, base_q)
        local, _ = c.multiplyTransforms(inv_p, inv_q, state[4], state[5])
        return np.array(local)

    def close(self) -> None:
        client = getattr(self, "_client", None)
        if client is not None:
            with contextlib.suppress(Exception):  # already disconnected
                client.disconnect()
            self._client = None

    def __enter__(self) -> OctarmSim:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def make_sim(snap: Mapping[str, Any], model: Mapping[str, Any] | None = None) -> OctarmSim:
    """The simulator as the bridge's parameters (OCTARM_BRIDGE_PARAMS) configure it; the bridge
    node and the headless runner both build it here. `model`: further OctarmParameters fields
    (what-if plants for diagnostics only)."""
    params = OctarmParameters(
        segments=snap["segments"],
        regulator_time_constant=snap["regulator_time_constant"],
        encoder_resolution=snap["encoder_resolution"],
        **(model or {}),
    )
    return OctarmSim(1.0 / snap["physics_rate"], params, substeps=snap["physics_substeps"])

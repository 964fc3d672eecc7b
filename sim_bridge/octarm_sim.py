"""PyBullet simulation of the OCTARM VI continuum arm (no ROS, no controller).

Nine pressure commands in (psi), nine actuator lengths out (m). The simulator only simulates.

Pseudo-rigid-body chain (docs/sources/octarm.md): each of the three sections is `segments` rigid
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

Two implementations of the sub-step's forces: the reference (numpy, M and b from PyBullet's
calculateMassMatrix and calculateInverseDynamics; OctarmSim's default) and the compiled one
that every runner uses through make_sim (sim_bridge/octarm_kernels.py: M and b from the
chain's geometry, equal to PyBullet's to rounding; the sub-step costs a tenth of the
reference's). test/test_sim_hot_path.py holds them equal.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pybullet as p

from robot_models.octarm_model import (
    ACTUATOR_ANGLES,
    ACTUATOR_NAMES,
    GRAVITY,
    N_ACTUATORS,
    P_MAX_PSI,
    PSI,
    OctarmParameters,
    derive,
)
from sim_bridge import bullet_capi, bullet_kernels, octarm_kernels
from sim_bridge.direct_client import DirectClient
from sim_bridge.octarm_actuation import Actuation

_substep = octarm_kernels.substep
# Bridge parameters that are OctarmParameters fields of the same name (actuation effects, noise).
ACTUATION_PARAMS = (
    "regulator_delay", "regulator_slew_rate", "pressure_hysteresis",
    "pressure_hysteresis_operators", "pressure_hysteresis_relative", "vent_resets_hysteresis",
    "encoder_noise", "encoder_seed",
)  # fmt: skip
_TORQUE = p.TORQUE_CONTROL
_get_joint_states = p.getJointStates
_set_motors = p.setJointMotorControlArray
_step_simulation = p.stepSimulation


class OctarmSim:
    """The OCTARM in its own PyBullet DIRECT client.

    Args:
        dt: time of one step() (s); the physics runs `substeps` steps of dt / substeps in it.
        params: OctarmParameters (the README's values by default).
        substeps: physics steps per step() (forces recomputed at each).
        gravity: m/s^2 along the world -z.
        compiled: the sub-step's forces from octarm_kernels, or (default) the numpy reference
            with PyBullet's mass matrix and inverse dynamics (module docstring). Every runner
            (bridge node, headless, diagnostics) builds its simulator with make_sim, which
            picks the compiled one.
        capi: (compiled only) drive PyBullet through its C API, each step() one compiled call
            for all its sub-steps (sim_bridge/bullet_capi.py; the same numbers to the bit as
            through pybullet's Python functions). Default: when compiled.
    """

    def __init__(
        self,
        dt: float = 0.002,
        params: OctarmParameters | None = None,
        substeps: int = 1,
        gravity: float = GRAVITY,
        compiled: bool = False,
        capi: bool | None = None,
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
        self.compiled = bool(compiled)
        self.capi = self.compiled if capi is None else bool(capi)
        if self.capi and not self.compiled:
            raise ValueError("capi: only with the compiled sub-step")
        self.gravity_acceleration = float(gravity)
        self.step_count = 0
        self.actuator_names = ACTUATOR_NAMES
        n = self.params.segments
        self.n_joints = 9 * n
        self._build_maps()
        self._client = bullet_capi.CapiClient() if self.capi else DirectClient()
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
        self._build_kernel_data()
        prm = self.params
        self._actuation: Actuation | None = None  # the base plant: no chain at all
        effects = (
            prm.regulator_delay, prm.regulator_slew_rate, prm.pressure_hysteresis,
            prm.pressure_hysteresis_operators, prm.pressure_hysteresis_relative,
        )  # fmt: skip
        if Actuation.wanted(*effects[:3], effects[4]):
            self._actuation = Actuation(
                N_ACTUATORS, self.dt, *effects, vent_resets_hysteresis=prm.vent_resets_hysteresis
            )
        self._noise: np.random.Generator | None = None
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

    def _build_kernel_data(self) -> None:
        """The compiled sub-step's flat arrays (octarm_kernels.KernelData), the chain's masses
        and inertias from PyBullet's own copy; the regulators, forces and state are views of
        its state array."""
        n, mdl, c = self.n_joints, self.model, self._client
        kd = octarm_kernels.KernelData(n, N_ACTUATORS)
        v = kd.views
        v["A"][:] = self.A
        v["C"][:] = self._C
        v["k"][:], v["q_rest"][:] = self._k, self._q_rest
        v["a"][:], v["L_b"][:], v["friction"][:] = mdl.a, mdl.L_b, self._friction
        for j in self._joints:
            info = c.getDynamicsInfo(self._body, j)
            v["link"][j] = (info[0], *info[2])
        v["jtype"][:] = [j % 3 for j in range(n)]  # REVOLUTE_X, REVOLUTE_Y, PRISMATIC_Z (_load)
        kd.set_header(
            decay=self._decay, mean_factor=self._mean_factor, h=self.h, v_s=self._v_s, psi=PSI,
            g_x=0.0, g_y=0.0, g_z=self.gravity_acceleration, p_max=P_MAX_PSI,
        )  # fmt: skip
        kd.check()
        v["pressure"][:] = self.pressure_psi
        self.pressure_psi, self.force = v["pressure"], v["force"]  # (9,) views, as before
        self._kd = kd
        self._q_buf, self._qd_buf = v["q"], v["qd"]
        self._last_forces: list[float] = [0.0] * n  # what PyBullet was handed (physics_floor)
        if self.capi:
            self._handle = c.handle
            self._joint_array = np.array(self._joints, dtype=np.int32)
            dofs = [c.joint_info(self._body, j).u_index for j in self._joints]
            self._dofs = np.array(dofs, dtype=np.int32)
            self._jsbuf = np.zeros(bullet_capi.JOINT_SENSOR_DOUBLES)
            self._cid = -1
        else:
            self._cid = c.client_id

    @property
    def last_forces(self) -> list[float]:
        """The generalised forces handed to PyBullet at the last sub-step (physics_floor)."""
        return self._kd.views["Q"].tolist() if self.capi else self._last_forces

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
        if self.capi:  # the kernel's q, qd always hold the current state
            self._read(bullet_kernels.read_joint_states(
                self._handle, self._body, self._joint_array, self._q_buf, self._qd_buf,
                self._jsbuf,
            ))  # fmt: skip
            self._state = (self._q_buf, self._qd_buf)
        self.pressure_psi[:] = 0.0
        self.force[:] = 0.0
        self.step_count = 0
        if self._actuation is not None:
            self._actuation.reset()
        if self.params.encoder_noise > 0.0:
            self._noise = np.random.default_rng(self.params.encoder_seed)
            self._noise_k = -1  # the step whose noise _noise_now holds

    def _q_qd(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) of the current physics state, read from PyBullet once (a step and a reset
        drop it; about 10 us for the 27-joint chain). Internal arrays (the compiled sub-step's
        input, overwritten by the next read): do not modify or keep."""
        state = self._state
        if state is None:
            states = _get_joint_states(self._body, self._joints, physicsClientId=self._cid)
            q, qd = self._q_buf, self._qd_buf
            q[:] = [s[0] for s in states]
            qd[:] = [s[1] for s in states]
            state = self._state = (q, qd)
        return state

    def step(self, command_psi: np.ndarray) -> None:
        """Regulators follow `command_psi` (9,) (clamped to 0..130 psi) for dt; physics steps.
        A NaN command is refused (ValueError) before anything changes; +-inf is clamped.

        Damping and friction are integrated linearly implicitly (module docstring): with
        M (q) the chain's mass matrix, b the bias forces (gravity, Coriolis: PyBullet's inverse
        dynamics at zero acceleration), f (q, v) our generalised forces and J = df/dv (the
        viscous damping and the friction's slope, negative semi-definite),
            (M - h J) dv = h (f - b),
        and the force handed to PyBullet is f + J dv, so that its semi-implicit Euler step
        lands on v + dv: the backward-Euler velocity for the dissipative terms.
        """
        self._step(command_psi, 1.0)

    def step_pa(self, command_pa: np.ndarray) -> None:
        """step() with the command in Pa (the ROS interface's unit)."""
        self._step(command_pa, PSI)

    def _step(self, command, div: float) -> None:
        """step() for the command `command` / div psi."""
        if self._actuation is not None:  # delay, slew, hysteresis (octarm_actuation.py)
            cmd = np.asarray(command, dtype=float) / div
            if np.any(np.isnan(cmd)):  # refused before any state changes
                raise ValueError(f"command must not be NaN, got {np.asarray(command).tolist()}")
            cmd = np.clip(cmd, 0.0, P_MAX_PSI)
            if cmd.shape != (N_ACTUATORS,):  # a scalar broadcasts; a wrong length raises
                cmd = np.broadcast_to(cmd, (N_ACTUATORS,))
            command, div = np.ascontiguousarray(self._actuation.update(cmd)), 1.0
        if not self.compiled:
            cmd = np.clip(np.asarray(command, dtype=float) / div, 0.0, P_MAX_PSI)
            if np.any(np.isnan(cmd)):
                raise ValueError(f"command must not be NaN, got {np.asarray(command).tolist()}")
            for _ in range(self.substeps):
                self._physics_step(self._forces_reference(cmd))
            self.step_count += 1
            return
        cmd = np.asarray(command, dtype=float)
        if cmd.shape != (N_ACTUATORS,):  # as the arrays' broadcasting (ValueError)
            cmd = np.ascontiguousarray(np.broadcast_to(cmd, (N_ACTUATORS,)))
        const, state, Q = self._kd.const, self._kd.state, self._kd.views["Q"]
        if self.capi:
            if self._client is None:
                raise RuntimeError("the simulator is closed")
            outcome = octarm_kernels.step_through_capi(
                self._handle, self._body, self._joint_array, self._dofs, const, state, cmd, div,
                self.substeps, self._jsbuf,
            )  # fmt: skip
            self._outcome(outcome, cmd)
            self.step_count += 1
            return
        for _ in range(self.substeps):
            self._q_qd()  # into the kernel's q, qd
            self._outcome(_substep(const, state, cmd, div), cmd)
            self._physics_step(Q.tolist())
        self.step_count += 1

    @staticmethod
    def _outcome(outcome: int, cmd: np.ndarray) -> None:
        if outcome == octarm_kernels.NOT_A_NUMBER:
            raise ValueError(f"command must not be NaN, got {cmd.tolist()}")
        if outcome == octarm_kernels.NOT_POSITIVE:
            raise np.linalg.LinAlgError("M - h J is not positive definite (state diverged)")
        if outcome != octarm_kernels.OK:
            raise RuntimeError(f"a PyBullet request failed in the step (outcome {outcome})")

    def _read(self, status: int) -> None:
        if status != bullet_capi.STATE_READ:
            raise RuntimeError(f"PyBullet's state request failed (status {status})")

    def _physics_step(self, forces: list[float]) -> None:
        """Hand PyBullet the generalised forces and step it (one sub-step, h)."""
        _set_motors(self._body, self._joints, _TORQUE, forces=forces, physicsClientId=self._cid)
        self._last_forces = forces
        _step_simulation(physicsClientId=self._cid)
        self._state = None

    def _forces_reference(self, cmd: np.ndarray) -> list[float]:
        """The numpy reference of one sub-step's forces (step()'s docstring), cmd clamped psi;
        advances the regulators and sets self.force, as the compiled sub-step does."""
        mdl, c, h = self.model, self._client, self.h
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
        return Q.tolist()

    def joint_q_qd(self) -> tuple[np.ndarray, np.ndarray]:
        """The chain's joint coordinates and rates (rad, m; rad/s, m/s)."""
        q, qd = self._q_qd()
        return q.copy(), qd.copy()

    def true_lengths(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact actuator lengths (m) and rates (m/s) from the segment geometry."""
        q, qd = self._q_qd()
        return self.A @ q, self.A @ qd

    def measured_lengths(self) -> np.ndarray:
        """What the string encoders report: lengths quantised to encoder_resolution (m).
        A fresh array: the caller may keep it."""
        q, _ = self._q_qd()
        L = self.A @ q
        if self._noise is not None:  # encoder noise, before the quantiser: the step's k-th draw
            while self._noise_k < self.step_count:  # however often a step is read, or skipped
                self._noise_now = self._noise.normal(0.0, self.params.encoder_noise, L.shape)
                self._noise_k += 1
            L += self._noise_now
        res = self.params.encoder_resolution
        if res > 0.0:  # np.round(L / res) * res, in place
            np.divide(L, res, out=L)
            np.rint(L, out=L)
            np.multiply(L, res, out=L)
        return L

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


def make_sim(
    snap: Mapping[str, Any], model: Mapping[str, Any] | None = None, compiled: bool = True
) -> OctarmSim:
    """The simulator as the bridge's parameters (OCTARM_BRIDGE_PARAMS) configure it; the bridge
    node and the headless runner both build it here (so both run the same sub-step: compiled,
    unless told otherwise). `model`: further OctarmParameters fields (what-if plants for
    diagnostics only)."""
    params = OctarmParameters(
        segments=snap["segments"],
        regulator_time_constant=snap["regulator_time_constant"],
        encoder_resolution=snap["encoder_resolution"],
        **{name: snap[name] for name in ACTUATION_PARAMS},
        **(model or {}),
    )
    return OctarmSim(
        1.0 / snap["physics_rate"], params, substeps=snap["physics_substeps"], compiled=compiled
    )

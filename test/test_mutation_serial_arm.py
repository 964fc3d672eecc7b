"""The 6-DOF Newton-Euler regressors (wam_control/serial_arm_regressors.py) on a model built
inside each test (the module fixtures elsewhere build theirs once, so mutmut maps the model's
construction to their first test only): the nominal W_y of (2.38) against the simulator's M,
V_m, G, F_d, the tool rotation of the length-linear forward kinematics against PyBullet, the
joint angles with J3 locked and the arm description's checks (issue 22)."""

from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.wam_dynamics import ReducedDynamics
from sim_bridge.wam_sim import WamSim
from wam_control import quaternion as Q
from wam_control.serial_arm_regressors import SerialArm, SerialArmModel
from wam_control.spatial_structure import FREE, LOCKED, WAM6, true_dynamic_parameters
from wam_control.spatial_task_space_params import SPATIAL_START

START = np.array(SPATIAL_START)[list(FREE)]


def test_nominal_regressor_and_forward_kinematics_of_a_fresh_model() -> None:
    model = SerialArmModel(WAM6)
    phi_d, f_d = true_dynamic_parameters()
    rng = np.random.default_rng(31)
    with WamSim("wam7") as sim:
        dyn = ReducedDynamics(sim, FREE, LOCKED)
        for _ in range(3):
            theta = START + rng.uniform(-0.5, 0.5, 6)
            theta_dot, v = rng.uniform(-1.5, 1.5, 6), rng.uniform(-1.0, 1.0, 6)
            acc = rng.uniform(-3.0, 3.0, (6, 6))
            cyc = model.cycle(theta, WAM6.phi_j())
            cyc.rates(theta_dot, v)
            y = cyc.regressor(theta_dot, acc)
            assert y.shape == (6, 76 * 6 + 6)
            blocks = y[:, :456].reshape(6, 6, 76)
            M = dyn.M(theta)
            np.testing.assert_allclose(
                blocks[:, 0] @ phi_d + y[:, 456:] @ f_d,
                M @ acc[:, 0]
                + dyn.Vm_times(theta, theta_dot, v)
                + dyn.G(theta)
                + dyn.Fd() @ theta_dot,
                rtol=1e-8,
                atol=1e-8,
            )
            for k in range(5):
                np.testing.assert_allclose(blocks[:, 1 + k] @ phi_d, M @ acc[:, 1 + k], atol=1e-8)
            np.testing.assert_array_equal(y[:, 456:], np.diag(theta_dot))  # F_d theta_dot
            q = np.zeros(7)
            q[list(FREE)] = theta
            sim.reset(q)
            p, quat = sim.end_effector_pose()
            p_m, R_m = model.forward(theta, WAM6.phi_j())
            np.testing.assert_allclose(p_m, p, atol=1e-12)
            np.testing.assert_allclose(R_m, Q.rotation(Q.from_xyzw(quat)), atol=1e-12)
            with pytest.raises(ValueError):
                model.forward(theta, WAM6.phi_j()[:4])
            with pytest.raises(ValueError):
                model.frames(theta[:5])


def test_full_angles_and_the_description_checks() -> None:
    theta = np.array([0.1, 0.2, 0.4, 0.5, 0.6, 0.7])
    np.testing.assert_array_equal(WAM6.full_angles(theta), [0.1, 0.2, 0.0, 0.4, 0.5, 0.6, 0.7])
    dh = ((0.1, 0.0, 0.0), (0.2, 0.0, 0.0))
    SerialArm(dh, (0, 1), {}, (0.0, 0.0, 0.0), 9.81, ((0, "a"), (1, "a")))  # rows 0 and n - 1
    with pytest.raises(ValueError, match=r"^every joint must be either free or locked, once$"):
        SerialArm(dh, (0,), {}, (0.0, 0.0, 0.0), 9.81, ())
    for bad in ((0, "x"), (2, "a"), (-1, "d")):
        with pytest.raises(
            ValueError, match=rf"^bad kinematic parameter \{bad!r}$".replace(")", r"\)")
        ):
            SerialArm(dh, (0, 1), {}, (0.0, 0.0, 0.0), 9.81, (bad,))

"""The 6-DOF controller's W_y (2.38) reads no true length (wam_control/length_free_regressor.py).

(a) With the true parameters, the base regression W_y phi_y equals the simulator's own
M a + V_m v + G + F_d theta' (PyBullet, sim_bridge/wam_dynamics.py) plus the products with
the true lengths, sum_k L_k M b_k; (b) perturbing the model's lengths (or making them NaN)
leaves W_y as it is, bit for bit, and changes only phi_y, which then gives the perturbed arm's
dynamics (the term-by-term Newton-Euler regressor of a model with those lengths); (c) the
numba kernel's W_y equals the numpy reference's.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.wam_dynamics import ReducedDynamics
from sim_bridge.wam_sim import WamSim
from wam_control.length_free_regressor import (
    LengthFreeCycle,
    LengthFreeTerms,
    base_layout,
    base_parameters,
    length_free_arm,
)
from wam_control.serial_arm_regressors import SerialArmModel
from wam_control.spatial_compiled import CompiledSpatialLaw
from wam_control.spatial_structure import FREE, LOCKED, WAM6, true_dynamic_parameters
from wam_control.spatial_task_space_cycle import LOGGED_PHI_Y, SIGNALS, trajectory_from
from wam_control.spatial_task_space_params import SPATIAL_START, SPATIAL_TASK_SPACE_PARAMS

START = np.array(SPATIAL_START)[list(FREE)]


def states(k: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        theta = START + rng.uniform(-0.6, 0.6, 6)
        yield (
            theta,
            rng.uniform(-1.5, 1.5, 6),
            rng.uniform(-1.5, 1.5, 6),
            rng.normal(size=(6, 6)),
            rng,
        )


def w_y(model: SerialArmModel, theta, phi_hat, theta_dot, v, acc) -> np.ndarray:
    """Y = -W_y of the controller's numpy path for `model`."""
    cyc = LengthFreeCycle(model, theta, phi_hat, LengthFreeTerms(model), base_layout(model.arm))
    cyc.rates(theta_dot, v)
    return cyc.regressor(theta_dot, acc)


def test_base_layout_is_a_reduction():
    lay = base_layout(WAM6)
    assert lay.size < 462 and lay.T.shape == (lay.size, len(lay.raw_keys))
    assert lay.residual < 1e-10  # the dropped raw columns are combinations of the kept ones
    assert set(lay.group.tolist()) == {0, 1, 2}


def test_regression_equals_the_simulator_for_the_true_parameters():
    phi_d, f_d = true_dynamic_parameters()
    L = WAM6.phi_j()
    phi_y = base_parameters(WAM6, phi_d, f_d, L)
    model = SerialArmModel(WAM6)
    with WamSim("wam7") as sim:
        dyn = ReducedDynamics(sim, FREE, LOCKED)
        for theta, theta_dot, v, acc, rng in states(6, seed=5):
            phi_hat = L * rng.uniform(0.75, 1.25, 5)  # J_hat's estimates: not the truth
            y = w_y(model, theta, phi_hat, theta_dot, v, acc)
            M = dyn.M(theta)
            expected = (
                M @ (acc[:, 0] + acc[:, 1:] @ L)  # theta_ddot_r = a + sum_k L_k b_k
                + dyn.Vm_times(theta, theta_dot, v)
                + dyn.G(theta)
                + dyn.Fd() @ theta_dot
            )
            np.testing.assert_allclose(y @ phi_y, expected, rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("seed", range(3))
def test_regressor_never_reads_the_true_lengths(seed):
    rng = np.random.default_rng(100 + seed)
    phi_d, f_d = true_dynamic_parameters()
    L_true = WAM6.phi_j()
    L_other = L_true * rng.uniform(0.5, 1.5, 5)
    true_model = SerialArmModel(WAM6)
    other_model = SerialArmModel(length_free_arm(WAM6, L_other))
    nan_model = SerialArmModel(length_free_arm(WAM6, np.full(5, np.nan)))
    phi_true = base_parameters(WAM6, phi_d, f_d, L_true)
    phi_other = base_parameters(other_model.arm, phi_d, f_d, L_other)
    assert np.abs(phi_other - phi_true).max() > 1e-3 * np.abs(phi_true).max()
    for theta, theta_dot, v, acc, r in states(3, seed=seed):
        phi_hat = L_true * r.uniform(0.75, 1.25, 5)
        y = w_y(true_model, theta, phi_hat, theta_dot, v, acc)
        np.testing.assert_array_equal(w_y(other_model, theta, phi_hat, theta_dot, v, acc), y)
        np.testing.assert_array_equal(w_y(nan_model, theta, phi_hat, theta_dot, v, acc), y)
        # only phi_y carries the lengths: it gives the perturbed arm's own dynamics
        kin = other_model.kinematics(theta, theta_dot)
        ne, ne_m = other_model.dynamic_batch(kin, theta_dot, v, acc[:, 0], acc[:, 1:].T)
        expected = ne @ np.r_[phi_d, f_d] + np.einsum("k,kjp,p->j", L_other, ne_m, phi_d)
        np.testing.assert_allclose(y @ phi_other, expected, rtol=1e-9, atol=1e-9)


def test_compiled_regressor_equals_the_reference_and_reads_no_length():
    params = SPATIAL_TASK_SPACE_PARAMS.snapshot()
    traj = trajectory_from(params)
    law = CompiledSpatialLaw(SerialArmModel(WAM6), traj, SIGNALS.slices, LOGGED_PHI_Y)
    other = SerialArmModel(length_free_arm(WAM6, WAM6.phi_j() * 1.3))
    law_other = CompiledSpatialLaw(other, traj, SIGNALS.slices, LOGGED_PHI_Y)
    model = SerialArmModel(WAM6)
    for theta, theta_dot, v, acc, rng in states(5, seed=9):
        phi_hat = WAM6.phi_j() * rng.uniform(0.75, 1.25, 5)
        y = law.base_regressor(theta, phi_hat, theta_dot, v, acc)
        ref = w_y(model, theta, phi_hat, theta_dot, v, acc)
        np.testing.assert_allclose(y, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        np.testing.assert_array_equal(
            law_other.base_regressor(theta, phi_hat, theta_dot, v, acc), y
        )

"""The base-parameter regressor W_y of (2.38) (wam_control/length_free_regressor.py): the
structure key with NaN at the uncertain lengths, the parameter names, the arm with other
lengths, and the base layout derived afresh (not the copy cached at import) against the
simulator's M, V_m, G, F_d (issue 22)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim_bridge.wam_dynamics import ReducedDynamics
from sim_bridge.wam_sim import WamSim
from wam_control import length_free_regressor as lf
from wam_control.serial_arm_regressors import N_LINK, SerialArmModel
from wam_control.spatial_structure import FREE, LOCKED, WAM6, true_dynamic_parameters
from wam_control.spatial_task_space_params import SPATIAL_START


def test_structure_key_hides_exactly_the_uncertain_lengths() -> None:
    dh, free, locked, gravity, kinematic = lf.structure_key(WAM6)
    assert (free, locked, gravity, kinematic) == (
        WAM6.free,
        tuple(sorted(WAM6.locked.items())),
        WAM6.gravity,
        WAM6.kinematic,
    )
    uncertain = set(WAM6.kinematic)
    for r, ((a, alpha, d), (a0, alpha0, d0)) in enumerate(zip(dh, WAM6.dh, strict=True)):
        assert alpha == alpha0
        assert math.isnan(a) if (r, "a") in uncertain else a == a0
        assert math.isnan(d) if (r, "d") in uncertain else d == d0
    # the values replaced: (row 2: a, d), (row 3: a), (row 4: d), (row 6: d)
    assert [math.isnan(x) for row in dh for x in (row[0], row[2])] == [
        *(False, False, False, False, True, True, True, False),
        *(False, True, False, False, False, True),
    ]


def test_length_free_arm_sets_the_uncertain_lengths() -> None:
    arm = lf.length_free_arm(WAM6, [1.0, 2.0, 3.0, 4.0, 5.0])  # d3, a3, a4, d5, d7
    assert arm.dh[2] == (2.0, WAM6.dh[2][1], 1.0)
    assert arm.dh[3] == (3.0, WAM6.dh[3][1], WAM6.dh[3][2])
    assert arm.dh[4] == (WAM6.dh[4][0], WAM6.dh[4][1], 4.0)
    assert arm.dh[6] == (WAM6.dh[6][0], WAM6.dh[6][1], 5.0)
    assert arm.dh[:2] == WAM6.dh[:2] and arm.dh[5] == WAM6.dh[5]
    for wrong in ([1.0] * 4, [1.0] * 6):
        with pytest.raises(ValueError):
            lf.length_free_arm(WAM6, wrong)


def test_key_names() -> None:
    assert lf.key_name(("F", 2), WAM6) == "f_d4"  # free joint 2 is J4
    assert lf.key_name(("A", 1, ()), WAM6) == "Ja2"
    assert lf.key_name(("A", 5, (4,)), WAM6) == "Ja7*d7"
    assert lf.key_name(("L", 3, 1, (0, 2)), WAM6) == "L4.mcx*d3*a4"
    assert lf.key_name(("L", 0, 9, ()), WAM6) == "L1.Izz"
    unnamed = replace(WAM6, names=())
    assert lf.key_name(("L", 6, 0, (1, 4)), unnamed) == "L7.m*a3*d7"
    assert lf._mono(0, 3, 1, 0) == (0, 2)


def _raw_parameters(keys, phi_d, f_d, L) -> np.ndarray:
    """phi_raw by the module docstring: mu(L) pi_ip, J_a,j mu(L), f_d,j."""
    n = WAM6.n_links
    out = []
    for key in keys:
        if key[0] == "F":
            out.append(f_d[key[1]])
            continue
        mu = math.prod(L[m] for m in key[-1])
        out.append(
            mu * (phi_d[N_LINK * key[1] + key[2]] if key[0] == "L" else phi_d[N_LINK * n + key[1]])
        )
    return np.array(out)


def test_fresh_base_layout_regresses_the_simulator() -> None:
    """The layout derived again (raw layout, sampled raw regressor, preferred order, QR): a
    reduction whose W_y phi_y is M theta_ddot_r + V_m theta_dot_r + G + F_d theta_dot of the
    simulator, friction first, then by group."""
    lay = lf._base_layout.__wrapped__(lf.structure_key(WAM6))
    assert lay is not lf.base_layout(WAM6)
    assert lay.residual < 1e-10 and lay.size < 462
    assert lay.T.shape == (lay.size, len(lay.raw_keys))
    np.testing.assert_array_equal(lay.friction, np.arange(WAM6.n_free))
    assert lay.keys[: WAM6.n_free] == tuple(("F", j) for j in range(WAM6.n_free))
    assert np.all(np.diff(lay.group) >= 0) and set(lay.group.tolist()) == {0, 1, 2}
    phi_d, f_d = true_dynamic_parameters()
    L = WAM6.phi_j()
    phi_y = lay.T @ _raw_parameters(lay.raw_keys, phi_d, f_d, L)
    model = SerialArmModel(WAM6)
    terms = lf.LengthFreeTerms(model)
    rng = np.random.default_rng(7)
    start = np.array(SPATIAL_START)[list(FREE)]
    with WamSim("wam7") as sim:
        dyn = ReducedDynamics(sim, FREE, LOCKED)
        for _ in range(3):
            theta = start + rng.uniform(-0.6, 0.6, 6)
            theta_dot, v = rng.uniform(-1.5, 1.5, 6), rng.uniform(-1.5, 1.5, 6)
            acc = rng.normal(size=(6, 6))
            cyc = lf.LengthFreeCycle(model, theta, L * rng.uniform(0.75, 1.25, 5), terms, lay)
            cyc.rates(theta_dot, v)
            y = cyc.regressor(theta_dot, acc)
            expected = (
                dyn.M(theta) @ (acc[:, 0] + acc[:, 1:] @ L)
                + dyn.Vm_times(theta, theta_dot, v)
                + dyn.G(theta)
                + dyn.Fd() @ theta_dot
            )
            np.testing.assert_allclose(y @ phi_y, expected, rtol=1e-8, atol=1e-8)

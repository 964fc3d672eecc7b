"""The OCTARM model: constant-curvature kinematics, the PyBullet chain, regulators, encoders."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from robot_models.octarm_model import (
    L_MAX,
    L_MIN,
    OctarmParameters,
    cc_from_lengths,
    cc_tip_transform,
    lengths_from_cc,
    section_transform,
)
from sim_bridge.octarm_sim import OctarmSim

REPO = Path(__file__).resolve().parents[1]


def test_constant_curvature_maps_are_inverses():
    rng = np.random.default_rng(0)
    for _ in range(50):
        s, kappa, phi, d = rng.uniform(0.2, 0.5), rng.uniform(0.01, 3.0), rng.uniform(-3, 3), 0.07
        lengths = lengths_from_cc(s, kappa, phi, d)
        s2, k2, p2 = cc_from_lengths(*lengths, d)
        assert s2 == pytest.approx(s, rel=1e-12)
        assert k2 == pytest.approx(kappa, rel=1e-9)
        assert np.cos(p2 - phi) == pytest.approx(1.0, abs=1e-9)


def test_section_transform_is_an_arc():
    s, kappa, phi = 0.4, 2.0, 0.7
    T = section_transform(s, kappa, phi)
    # The tip lies on the circle of radius 1/kappa whose centre is at distance 1/kappa from the
    # base along the bending direction; the straight limit is a translation by s.
    centre = np.array([np.cos(phi), np.sin(phi), 0.0]) / kappa
    assert np.linalg.norm(T[:3, 3] - centre) == pytest.approx(1.0 / kappa, rel=1e-12)
    np.testing.assert_allclose(section_transform(s, 1e-9, phi)[:3, 3], [0, 0, s], atol=1e-9)
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)


def _uniform_q(sim: OctarmSim, s, theta, phi) -> np.ndarray:
    """Chain coordinates of constant-curvature sections: equal segments, equal bends."""
    n = sim.params.segments
    q = np.zeros(sim.n_joints)
    for k in range(3):
        for j in range(n):
            b = 3 * (k * n + j)
            q[b] = -theta[k] / n * np.sin(phi[k])  # about x: bends toward -y
            q[b + 1] = theta[k] / n * np.cos(phi[k])  # about y: bends toward +x
            q[b + 2] = s[k] / n
    return q


def test_chain_lengths_and_tip_match_constant_curvature():
    s, theta, phi = (0.35, 0.34, 0.42), (0.3, 0.4, 0.5), (0.4, 2.0, -1.0)
    tips = []
    for n in (3, 12):
        sim = OctarmSim(params=OctarmParameters(segments=n, encoder_resolution=0.0))
        try:
            sim.reset(_uniform_q(sim, s, theta, phi))
            L, _ = sim.true_lengths()
            tip = sim.tip_position()
        finally:
            sim.close()
        d = sim.params.radius
        expected = np.concatenate(
            [lengths_from_cc(s[k], theta[k] / s[k], phi[k], d[k]) for k in range(3)]
        )
        np.testing.assert_allclose(L, expected, rtol=0, atol=1e-12)
        tips.append(np.linalg.norm(tip - cc_tip_transform(expected, d)[:3, 3]))
    # The pseudo-rigid-body chain approaches the arc as the segments get shorter.
    assert tips[1] < 0.3 * tips[0] and tips[1] < 0.01 and tips[0] < 0.05


def test_length_limits_hold_at_0_and_130_psi():
    with OctarmSim(params=OctarmParameters(encoder_resolution=0.0)) as sim:
        np.testing.assert_allclose(sim.true_lengths()[0], np.repeat(L_MIN, 3), atol=1e-9)
        for _ in range(2500):
            sim.step(np.zeros(9))
        np.testing.assert_allclose(sim.true_lengths()[0], np.repeat(L_MIN, 3), atol=1e-3)
        for _ in range(5000):
            sim.step(np.full(9, 200.0))  # above the range: the regulators saturate at 130
        assert np.all(sim.pressure_psi <= 130.0)
        np.testing.assert_allclose(sim.true_lengths()[0], np.repeat(L_MAX, 3), atol=2e-3)


def test_regulator_lag_and_encoder_resolution():
    p = OctarmParameters(regulator_time_constant=0.05, encoder_resolution=1e-3)
    with OctarmSim(dt=0.002, params=p) as sim:
        cmd = np.full(9, 100.0)
        for _ in range(25):  # one time constant
            sim.step(cmd)
        np.testing.assert_allclose(sim.pressure_psi, 100.0 * (1 - np.exp(-1.0)), rtol=1e-9)
        sim.step(np.full(9, -50.0))
        assert np.all(sim.pressure_psi >= 0.0)
        m = sim.measured_lengths()
        np.testing.assert_allclose(m / 1e-3, np.round(m / 1e-3), atol=1e-9)
        assert np.abs(m - sim.true_lengths()[0]).max() <= 0.5e-3 + 1e-12


def test_bending_a_section_shortens_the_inner_actuator():
    with OctarmSim() as sim:
        for _ in range(2000):
            sim.step(np.array([80.0, 20.0, 20.0] + [40.0] * 6))
        L = sim.true_lengths()[0]
    assert L[0] > L[1] and L[0] > L[2]
    assert L[1] == pytest.approx(L[2], abs=2e-3)  # symmetric about actuator 1


def test_the_controller_imports_nothing_of_the_model():
    for path in (REPO / "octarm_control").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                model = name.startswith(("sim_bridge", "robot_models.octarm_model"))
                if model and path.name not in _RUNNERS:
                    pytest.fail(f"{path.name} imports {name}")


# The headless runner, the study, timing and diagnosis scripts build the simulator (the last
# reads its exact lengths, for diagnosis only); the experiment and the comparison name its
# plants (octarm_plants); the core, cycle, node, parameters and trajectory never do.
_RUNNERS = {
    "chapter3_headless.py",
    "chapter3_study.py",
    "bench.py",
    "chapter3_diagnose.py",
    "chapter3_experiment.py",
    "chapter3_compare.py",
}


def test_implicit_dissipation_lands_pybullet_on_the_backward_euler_velocity():
    """step() hands PyBullet f + J dv with (M - h J) dv = h (f - b): its semi-implicit Euler
    step must then give exactly v + dv (the sim's docstring); and the friction's stiff slope
    must not chatter: two sub-steps give nearly the same motion as one (open loop)."""
    import numpy.linalg as la

    runs = {}
    for n in (1, 2):
        with OctarmSim(substeps=n) as sim:
            for k in range(150):
                sim.step(np.full(9, 60.0) + 20.0 * np.sin(k / 15.0 + np.arange(9)))
            runs[n] = sim.true_lengths()[0]
            if n == 1:
                _, v0 = sim.joint_q_qd()
                captured = {}
                solve = la.solve

                def spy(a, b):
                    captured["dv"] = solve(a, b)
                    return captured["dv"]

                np.linalg.solve = spy
                try:
                    sim.step(np.full(9, 70.0))
                finally:
                    np.linalg.solve = solve
                _, v1 = sim.joint_q_qd()
                np.testing.assert_allclose(v1 - v0, captured["dv"], atol=1e-12)
    assert np.abs(runs[1] - runs[2]).max() < 2e-3


def test_the_plant_stays_physical_under_bang_bang_pressures():
    """Any command within the regulators' range must keep the simulation finite: every 10 ms
    each actuator jumps between 0 and 130 psi at random (the plant before implicit damping
    exploded within 4 s of this)."""
    rng = np.random.default_rng(0)
    with OctarmSim() as sim:
        cmd = np.zeros(9)
        for k in range(4000):  # 8 s at 500 Hz
            if k % 5 == 0:
                cmd = rng.choice([0.0, 130.0], size=9)
            sim.step(cmd)
            lengths, rates = sim.true_lengths()
            assert np.all(np.isfinite(lengths)) and np.all(np.isfinite(rates)), k
            assert np.all((lengths > 0.05) & (lengths < 0.8)), (k * sim.dt, lengths)

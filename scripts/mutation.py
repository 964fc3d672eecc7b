"""Mutation testing of the control-law modules with mutmut 3 (scripts/mutation.sh runs this).

For each law module: a scratch copy of the packages and of that module's focused fast tests under
.mutation/<module>/, a pyproject.toml there with the [tool.mutmut] section for the module, then
`mutmut run --max-children 1` and its results. Prints one table row per module (mutants, killed,
survived, other: timeouts, no covering test, ...) and writes the surviving mutants' diffs to
.mutation/<module>/survivors.diff. See docs/testing.md for the latest figures.

The numba-compiled modules (*_compiled.py, *_numba.py) are not mutated: they are checked against
the plain-numpy law modules below by the existing equality tests (test_*_compiled.py).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def packages() -> list[str]:
    """The project's top-level packages (every directory with an __init__.py): mutmut copies
    them all into mutants/, so that the tests import the mutated module's siblings from there."""
    skip = {"build", "install", "log", "test", "mutants"}
    return sorted(
        p.name
        for p in ROOT.iterdir()
        if (p / "__init__.py").is_file() and p.name not in skip and not p.name.startswith(".")
    )


CH2_PLANAR = ["test/test_planar_law_equations.py", "test/test_task_space_core.py"]
# W_y (2.38) by finite differences against the simulator's M, V_m, G, F_d (6 DOF)
CH2_SPATIAL_W_Y = (
    "test/test_spatial_regressors.py::test_dynamic_regressor_equals_2_38_from_the_simulator"
)
CH2_SPATIAL = [
    "test/test_mutation_spatial.py",
    "test/test_spatial_core.py",
    "test/test_spatial_regressors.py",
]
# The fast equation tests of test_octarm_control.py (not its closed-loop runs)
CH3 = [
    "test/test_mutation_octarm.py",
    "test/test_octarm_network.py",
    *(
        f"test/test_octarm_control.py::{name}"
        for name in (
            "test_trajectory_derivatives_match_finite_differences",
            "test_rise_law_3_9_and_its_integral",
            "test_network_learns_from_sat_of_e2_plus_dirty_derivative",
            "test_velocity_filter_tracks_a_ramp_through_quantisation",
        )
    ),
]
# Against independent statements only: not the compiled-equals-reference tests
CH4 = ["test/test_mutation_chapter4.py", "test/test_grasp_planner.py"]
SIGNALS = ["test/test_mutation_signals.py"]
# The observer stepped by hand and on sinusoids (not the buffered/compiled-equals tests)
OBSERVER = [
    "test/test_mutation_observer.py",
    *(
        f"test/test_velocity_observer.py::{name}"
        for name in (
            "test_discrete_update_is_the_observer_stepped_by_hand",
            "test_estimate_on_a_quantised_sinusoid",
            "test_linear_part_alone_lags_by_the_second_order_filter",
        )
    ),
]
POSE_TRAJECTORY = [
    "test/test_mutation_pose_trajectory.py",
    "test/test_spatial_regressors.py::test_pose_trajectory_rates_by_finite_differences",
]
# W_y (2.38) of the base parameters against the simulator and the printed law (not the
# compiled-equals-reference test)
LENGTH_FREE_W_Y = [
    *(
        f"test/test_length_free_regressor.py::{name}"
        for name in (
            "test_base_layout_is_a_reduction",
            "test_regression_equals_the_simulator_for_the_true_parameters",
            "test_regressor_never_reads_the_true_lengths",
        )
    ),
    "test/test_spatial_printed_law.py",
]
LENGTH_FREE = ["test/test_mutation_length_free.py", *LENGTH_FREE_W_Y]
SERIAL_ARM = [
    "test/test_mutation_serial_arm.py",
    "test/test_spatial_regressors.py",
    "test/test_spatial_core.py",
    *LENGTH_FREE_W_Y,
]

# module -> the focused tests that state its equations independently
TARGETS: dict[str, list[str]] = {
    "wam_control/planar2_law.py": CH2_PLANAR,
    "wam_control/planar2_structure.py": CH2_PLANAR,
    "wam_control/task_space_adaptive.py": [
        *CH2_PLANAR,
        "test/test_mutation_spatial.py",
        "test/test_spatial_core.py",
        CH2_SPATIAL_W_Y,
    ],
    "wam_control/quaternion.py": CH2_SPATIAL,
    "wam_control/spatial_structure.py": CH2_SPATIAL,
    "octarm_control/nn_rise.py": CH3,
    "control_core/neural_network.py": CH3,
    "octarm_control/velocity.py": CH3,
    "octarm_control/trajectory.py": CH3,
    "wam_control/grasp_planner.py": CH4,
    "wam_control/rise_joint.py": CH4,
    "wam_control/trajectories.py": SIGNALS,
    "wam_control/filters.py": SIGNALS,
    "octarm_control/velocity_observer.py": OBSERVER,
    "wam_control/spatial_trajectory.py": POSE_TRAJECTORY,
    "wam_control/length_free_regressor.py": LENGTH_FREE,
    "wam_control/serial_arm_regressors.py": SERIAL_ARM,
}
GROUPS = {
    "planar": [m for m in TARGETS if "planar2" in m or "task_space_adaptive" in m],
    "all": list(TARGETS),
}
LINE = re.compile(r"^\s+(\S+__mutmut_\d+): (.+)$")


def tests_for(module: str) -> list[str]:
    return TARGETS[module]


def prepare(module: str, work: Path, basetemp: Path) -> list[str]:
    """The scratch project for one module; returns its test files."""
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    pkgs = packages()
    for pkg in pkgs:
        shutil.copytree(ROOT / pkg, work / pkg, ignore=ignore)
    tests = tests_for(module)
    (work / "test").mkdir()
    # conftest.py and the test helpers (files not collected as tests), then the focused tests
    for f in (ROOT / "test").glob("*.py"):
        if not f.name.startswith("test_") or any(
            t.split("::")[0] == f"test/{f.name}" for t in tests
        ):
            shutil.copy2(f, work / "test" / f.name)
    config = "\n".join(
        [
            "",
            "[tool.mutmut]",
            f"source_paths = {pkgs!r}",
            f'only_mutate = ["{module}"]',
            f'pytest_add_cli_args = ["-q", "-p", "no:cacheprovider", "--basetemp={basetemp}"]',
            f"pytest_add_cli_args_test_selection = {tests!r}",
            "",
        ]
    )
    text = (ROOT / "pyproject.toml").read_text().replace("'", '"')
    (work / "pyproject.toml").write_text(text + config.replace("'", '"'))
    return tests


def run_module(module: str, workdir: Path, basetemp: Path, max_children: int) -> Counter[str]:
    work = workdir / Path(module).stem
    tests = prepare(module, work, basetemp)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # mutants/ must win
    mutmut = [sys.executable, "-m", "mutmut"]
    print(f"== {module}: mutmut on {' '.join(tests)}", flush=True)
    log = work / "mutmut.log"
    with log.open("w") as out:
        subprocess.run(
            [*mutmut, "run", "--max-children", str(max_children)],
            cwd=work,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            check=False,
        )
    res = subprocess.run(
        [*mutmut, "results", "--all", "true"],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    counts: Counter[str] = Counter()
    survivors = []
    for line in res.stdout.splitlines():
        m = LINE.match(line)
        if m:
            counts[m.group(2)] += 1
            if m.group(2) != "killed":
                survivors.append(m.group(1))
    if counts["not checked"] == sum(counts.values()):
        print(f"   mutmut did not run (a test failed before mutation?): see {log}", flush=True)
        return Counter()
    with (work / "survivors.diff").open("w") as out:
        for name in survivors:
            show = subprocess.run(
                [*mutmut, "show", name], cwd=work, env=env, capture_output=True, text=True
            )
            out.write(show.stdout + "\n")
    if not counts:
        print(f"   no results: see {log}", flush=True)
    return counts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "modules", nargs="*", default=["planar"], help="module paths, or 'planar' / 'all'"
    )
    ap.add_argument("--workdir", type=Path, default=ROOT / ".mutation")
    ap.add_argument(
        "--basetemp",
        type=Path,
        default=None,
        help="pytest --basetemp for the mutant runs (default: <workdir>/pytest_tmp)",
    )
    ap.add_argument("--max-children", type=int, default=1)
    ap.add_argument("--list", action="store_true", help="print the modules and their tests")
    args = ap.parse_args(argv)
    modules: list[str] = []
    for m in args.modules:
        for name in GROUPS.get(m, [m]):
            if name not in TARGETS:
                ap.error(f"unknown module {name!r}; one of {', '.join(TARGETS)}")
            modules.append(name)
    if args.list:
        for m in modules:
            print(m, " ".join(tests_for(m)))
        return 0
    workdir = args.workdir.resolve()
    basetemp = (args.basetemp or workdir / "pytest_tmp").resolve()
    rows = [(m, run_module(m, workdir, basetemp, args.max_children)) for m in modules]
    print(f"\n{'module':40} {'mutants':>8} {'killed':>7} {'survived':>9} {'other':>6}")
    for m, c in rows:
        total = sum(c.values())
        other = total - c["killed"] - c["survived"]
        print(f"{m:40} {total:8d} {c['killed']:7d} {c['survived']:9d} {other:6d}")
    print(f"\nsurvivors' diffs: {workdir}/<module>/survivors.diff")
    return 0


if __name__ == "__main__":
    sys.exit(main())

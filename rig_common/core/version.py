"""The package's name and installed version, for what the rig writes into its bags and runs."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

PACKAGE = "manipulator_rig"


def package_version() -> str:
    """The installed distribution's version; 'source' when run from a checkout not installed."""
    try:
        return version(PACKAGE)
    except PackageNotFoundError:
        return "source"


def software() -> str:
    """'manipulator_rig <version>': who wrote a bag or a run (shown by `rig bag info`)."""
    return f"{PACKAGE} {package_version()}"

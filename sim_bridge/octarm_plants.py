"""The OCTARM plants by name: bridge parameter values of the actuation effects
(sim_bridge/octarm_actuation.py, README_octarm.md "Actuation effects").

- hysteretic: the chapter 3 default. A 6 psi pressure play that holds at a 0 psi command (an
  actuator that braid friction keeps extended when vented) and 0.05 mm of encoder noise: of the
  plants tried, the nearest to the dissertation's baseline without the network, with a steady
  error (docs/chapter3.md; it does not reproduce that baseline within 25 %).
- ideal: every effect off, exact pneumatics and a noiseless encoder (the base model).

The bridge parameters' defaults are the hysteretic plant's (octarm_bridge_params).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

IDEAL: dict[str, Any] = {
    "regulator_delay": 0.0,
    "regulator_slew_rate": 0.0,
    "pressure_hysteresis": 0.0,
    "pressure_hysteresis_operators": 1,
    "pressure_hysteresis_relative": 0.0,
    "vent_resets_hysteresis": True,
    "encoder_resolution": 1e-4,
    "encoder_noise": 0.0,
}
HYSTERETIC: dict[str, Any] = {
    **IDEAL,
    "pressure_hysteresis": 6.0,
    "vent_resets_hysteresis": False,
    "encoder_noise": 5e-5,
}
PLANTS: dict[str, dict[str, Any]] = {"hysteretic": HYSTERETIC, "ideal": IDEAL}


def plant_name(bridge: Mapping[str, Any]) -> str:
    """The name of the plant that bridge parameters `bridge` select ("custom": none)."""
    for name, plant in PLANTS.items():
        if all(bridge.get(k, v) == v for k, v in plant.items()):
            return name
    return "custom"

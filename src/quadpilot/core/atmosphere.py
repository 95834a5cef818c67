"""US Standard Atmosphere 1976 inside compiled code.

The source of truth is ``fluids.atmosphere.ATMOSPHERE_1976``; this module evaluates the same
layered model (the standard's base geopotential heights, lapse rates, base temperatures and base
pressures, taken from ``fluids`` itself) so that the integration loop can ask for the density at
every RK4 stage without leaving compiled code.  The tests hold it to ``fluids`` at 1e-12.
Altitudes are *geometric* (metres above mean sea level), as in the standard's tables.
"""

import math

import numpy as np
from fluids import atmosphere as _fluids_atmosphere

from quadpilot.core._jit import jit

EARTH_RADIUS = float(_fluids_atmosphere.r0)  # m, the standard's r0 for geopotential height
STANDARD_GRAVITY = float(_fluids_atmosphere.g0)  # m/s²
MOLAR_MASS = float(_fluids_atmosphere.M0)  # kg/kmol, sea-level air
GAS_CONSTANT = 8314.32  # J/(kmol·K), the value the 1976 standard uses

LAYER_BASE_HEIGHT = np.array(_fluids_atmosphere.H_std, dtype=np.float64)  # geopotential m
LAYER_LAPSE_RATE = np.array(_fluids_atmosphere.T_grad, dtype=np.float64)  # K per geopotential m
LAYER_BASE_TEMPERATURE = np.array(_fluids_atmosphere.T_std, dtype=np.float64)  # K
LAYER_BASE_PRESSURE = np.array(_fluids_atmosphere.P_std, dtype=np.float64)  # Pa
LAYER_COUNT = LAYER_BASE_HEIGHT.shape[0]


@jit
def _layer(geopotential_height: float) -> int:
    # The layer whose base lies below the height; heights on a base belong to the layer beneath,
    # the convention of the standard's own algorithm (and of fluids).
    if geopotential_height <= 0.0:
        return 0
    for index in range(1, LAYER_COUNT):
        if LAYER_BASE_HEIGHT[index] >= geopotential_height:
            return index - 1
    return int(LAYER_COUNT - 1)


@jit
def temperature_pressure_density(altitude: float) -> tuple[float, float, float]:
    """Temperature (K), pressure (Pa) and density (kg/m³) at a geometric altitude (m)."""
    height = EARTH_RADIUS * altitude / (EARTH_RADIUS + altitude)
    index = _layer(height)
    base_temperature = LAYER_BASE_TEMPERATURE[index]
    lapse_rate = LAYER_LAPSE_RATE[index]
    above_base = height - LAYER_BASE_HEIGHT[index]
    temperature = base_temperature + lapse_rate * above_base
    if lapse_rate == 0.0:
        exponent = -STANDARD_GRAVITY * MOLAR_MASS * above_base / (GAS_CONSTANT * base_temperature)
        pressure = LAYER_BASE_PRESSURE[index] * math.exp(exponent)
    else:
        exponent = STANDARD_GRAVITY * MOLAR_MASS / (GAS_CONSTANT * lapse_rate)
        pressure = LAYER_BASE_PRESSURE[index] * (base_temperature / temperature) ** exponent
    density = pressure * MOLAR_MASS / (GAS_CONSTANT * temperature)
    return temperature, pressure, density


@jit
def density(altitude: float) -> float:
    """Air density (kg/m³) at a geometric altitude (m)."""
    return temperature_pressure_density(altitude)[2]


SEA_LEVEL_DENSITY = float(_fluids_atmosphere.ATMOSPHERE_1976(0.0).rho)  # ρ0, kg/m³

"""The atmosphere against the published US Standard Atmosphere 1976 table and against fluids."""

from __future__ import annotations

import math

import pytest
from fluids.atmosphere import ATMOSPHERE_1976
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

import quadpilot as qp
from quadpilot.core.atmosphere import SEA_LEVEL_DENSITY, temperature_pressure_density

# U.S. Standard Atmosphere, 1976 (NOAA/NASA/USAF), Table I, geometric altitude:
# altitude m, temperature K, pressure Pa, density kg/m³, as printed.
USSA_1976_TABLE = [
    (0.0, "288.150", "1.01325E+05", "1.2250E+00"),
    (1000.0, "281.651", "8.9876E+04", "1.1117E+00"),
    (5000.0, "255.676", "5.4048E+04", "7.3643E-01"),
    (11000.0, "216.774", "2.2700E+04", "3.6480E-01"),
]


def _matches_printed(value: float, printed: str) -> bool:
    """True when ``value`` rounds to the printed figure (within half a unit in its last place)."""
    mantissa = printed.split("E")[0]
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    exponent = int(printed.split("E")[1]) if "E" in printed else 0
    half_unit = 0.5 * 10.0 ** (exponent - decimals)
    return abs(value - float(printed)) <= half_unit * (1 + 1e-9)


@pytest.mark.parametrize(("altitude", "temperature", "pressure", "density"), USSA_1976_TABLE)
def test_compiled_atmosphere_matches_published_table(
    altitude: float, temperature: str, pressure: str, density: str
) -> None:
    t, p, rho = temperature_pressure_density(altitude)
    assert _matches_printed(t, temperature)
    assert _matches_printed(p, pressure)
    assert _matches_printed(rho, density)


@pytest.mark.parametrize(("altitude", "temperature", "pressure", "density"), USSA_1976_TABLE)
def test_fluids_matches_published_table(
    altitude: float, temperature: str, pressure: str, density: str
) -> None:
    state = ATMOSPHERE_1976(altitude)
    assert _matches_printed(state.T, temperature)
    assert _matches_printed(state.P, pressure)
    assert _matches_printed(state.rho, density)


def test_table_check_can_fail() -> None:
    assert not _matches_printed(1.11176, "1.1117E+00")
    assert not _matches_printed(281.6516, "281.651")


@given(st.floats(min_value=-5000.0, max_value=86000.0))
def test_compiled_atmosphere_agrees_with_fluids(altitude: float) -> None:
    reference = ATMOSPHERE_1976(altitude)
    t, p, rho = temperature_pressure_density(altitude)
    assert t == pytest.approx(reference.T, rel=1e-12)
    assert p == pytest.approx(reference.P, rel=1e-12)
    assert rho == pytest.approx(reference.rho, rel=1e-12)


@pytest.mark.parametrize("altitude", [0.0, 11000.0, 11019.1, 20000.0, 20063.1, 32000.0, 84852.0])
def test_layer_boundaries_agree_with_fluids(altitude: float) -> None:
    t, _, rho = temperature_pressure_density(altitude)
    assert rho == pytest.approx(ATMOSPHERE_1976(altitude).rho, rel=1e-12)
    assert t == pytest.approx(ATMOSPHERE_1976(altitude).T, rel=1e-12)


def test_environment_density() -> None:
    assert qp.Environment(atmosphere="none").density(5000.0) == SEA_LEVEL_DENSITY
    assert qp.Environment().density(5000.0) == pytest.approx(ATMOSPHERE_1976(5000.0).rho,
                                                                rel=1e-12)
    assert math.isclose(SEA_LEVEL_DENSITY, 1.225, rel_tol=1e-5)


@pytest.mark.parametrize(
    ("fields", "field"),
    [
        ({"gravity": -1.0}, "gravity"),
        ({"gravity": math.nan}, "gravity"),
        ({"atmosphere": "isa"}, "atmosphere"),
        ({"origin_elevation": 1e6}, "origin_elevation"),
        ({"wind": 3.0}, "wind"),
    ],
)
def test_bad_environment_is_refused(fields: dict[str, object], field: str) -> None:
    with pytest.raises(ValidationError) as error:
        qp.Environment(**fields)  # type: ignore[arg-type]
    assert field in str(error.value)

from __future__ import annotations

import pytest

import quadpilot as qp


@pytest.fixture
def vehicle() -> qp.Vehicle:
    return qp.Vehicle.preset("luukkonen2011")


@pytest.fixture
def no_atmosphere() -> qp.Environment:
    return qp.Environment(atmosphere="none")

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import quadpilot as qp
import quadpilot.plots


@pytest.fixture
def vehicle() -> qp.Vehicle:
    """The paper's vehicle in the paper's drag-free model (the preset carries Luukkonen's drag:
    tests/test_aerodynamics.py flies it)."""
    return qp.Vehicle.preset("luukkonen2011", aerodynamics=None)


@pytest.fixture
def no_atmosphere() -> qp.Environment:
    return qp.Environment(atmosphere="none")


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[Any]]:
    """The figures the plot functions would save, kept instead of saved (closed afterwards)."""
    figures: list[Any] = []

    def keep(figure: Any, path: Any) -> Path:
        figures.append(figure)
        return Path(path)

    monkeypatch.setattr(quadpilot.plots, "save_figure", keep)
    yield figures
    import matplotlib.pyplot as plt

    for figure in figures:
        plt.close(figure)

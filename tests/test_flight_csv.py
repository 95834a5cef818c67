"""flight.csv: every float read back bit for bit, the header, and a file that appears whole or not
at all (issue 17: the fast writer)."""

from __future__ import annotations

import csv
import math
import struct
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import quadpilot as qp
from quadpilot.flight import CORE_COLUMNS, QUATERNION_COLUMNS
from quadpilot.io import write_csv

VEHICLE = qp.Vehicle.preset("luukkonen2011", aerodynamics=None)

AWKWARD = [
    1e-300, 5e-324, -5e-324, sys.float_info.min, sys.float_info.min / 3, sys.float_info.max,
    -sys.float_info.max, 0.1, 1 / 3, -2 / 3, float(2**53 + 1), float(2**53 + 2), float(2**63),
    1e16, 1e21, 1e22, 1e23, 123456789012345678.0, 1e-7, 1e-5, 0.001, 620.50478747159389,
    -0.0, 0.0, 1.0, -1.0, math.nan, -math.nan, math.inf, -math.inf,
]


def _from_bits(bits: int) -> float:
    return float(struct.unpack("<d", struct.pack("<Q", bits))[0])


FLOATS = st.one_of(
    st.sampled_from(AWKWARD),
    st.floats(width=64),  # any float64: subnormals, ±0, ±inf and NaN included
    st.integers(0, 2**64 - 1).map(_from_bits),  # any bit pattern, NaNs with payloads too
    st.integers(-(2**63), 2**63).map(float),  # large whole numbers
)


def _same(read: np.ndarray, written: np.ndarray) -> bool:
    """Bit for bit as a float64 compares: equal, NaN where NaN, and the sign of every zero (the
    sign and payload of a NaN are not kept)."""
    numbers = ~np.isnan(written)
    return bool(np.array_equal(read, written, equal_nan=True)
                and np.array_equal(np.signbit(read[numbers]), np.signbit(written[numbers])))


def _significant_digits(text: str) -> str:
    mantissa = text.lstrip("-").split("e")[0].replace(".", "")
    return mantissa.lstrip("0").rstrip("0")


def _flight(values: np.ndarray) -> qp.Flight:
    """A Flight whose every logged number is taken from ``values``, (n, 22): t, the 12 states,
    the 4 rotor speeds, the quaternion and one channel."""
    return qp.Flight(t=values[:, 0], states=values[:, 1:13], rotor_speeds=values[:, 13:17],
                     vehicle=VEHICLE, environment=qp.Environment(), dt=0.001,
                     quaternion=values[:, 17:21], channels={"extra": values[:, 21]})


def _table(flight: qp.Flight) -> np.ndarray:
    return np.column_stack(list(flight.table().values()))


@settings(max_examples=150, deadline=None)
@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 12), st.just(22)), elements=FLOATS))
def test_every_float_reads_back_bit_for_bit(values: np.ndarray) -> None:
    flight = _flight(values)
    written = _table(flight)
    with tempfile.TemporaryDirectory() as folder:
        path = flight.to_csv(Path(folder) / "flight.csv")
        with open(path, encoding="utf-8", newline="") as handle:
            header, *rows = list(csv.reader(handle))
        loaded = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    assert header == flight.columns()
    cells = np.array([[float(cell) for cell in row] for row in rows])
    assert _same(cells, written)
    assert _same(loaded, written)
    for row, numbers in zip(rows, written, strict=True):  # and in the shortest such form
        for cell, number in zip(row, numbers, strict=True):
            if math.isfinite(number):
                assert _significant_digits(cell) == _significant_digits(repr(float(number)))


def test_the_awkward_values_read_back_and_keep_their_form(tmp_path: Path) -> None:
    path = write_csv(tmp_path / "values.csv", {"value": np.array(AWKWARD)})
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[0] == "value"
    assert _same(np.array([float(line) for line in lines[1:]]), np.array(AWKWARD))
    text = dict(zip(map(repr, AWKWARD), lines[1:], strict=True))  # by repr: -0.0 is not 0.0
    assert text["-0.0"] == "-0" and text["0.0"] == "0"  # as np.savetxt's %.17g wrote them
    assert text["inf"] == "inf" and text["-inf"] == "-inf"
    assert [line for line in lines if "nan" in line] == ["nan", "nan"]  # NaN and -NaN
    assert text["620.5047874715939"] == "620.5047874715939"  # shortest: %.17g gave ...59389
    assert text["0.1"] == "0.1" and text["1.0"] == "1" and text["5e-324"] == "5e-324"


def test_the_header_is_the_column_names_in_order(tmp_path: Path) -> None:
    flight = qp.hold_attitude(VEHICLE, [0, 0, -10, 0, 0, 0, 0, 0, 0, 0, 0, 0], [0.1, 0, 0], 0.01)
    path = flight.to_csv(tmp_path / "flight.csv")
    header = path.read_text(encoding="utf-8").splitlines()[0]
    assert header == ",".join(flight.columns())  # as np.savetxt wrote it: no quotes
    assert flight.columns()[:22] == [*CORE_COLUMNS, *QUATERNION_COLUMNS]
    assert flight.columns()[22:25] == ["x_ref", "y_ref", "altitude_ref"]
    assert len(path.read_text(encoding="utf-8").splitlines()) == 1 + len(flight)


def test_a_name_that_needs_quotes_is_quoted(tmp_path: Path) -> None:
    path = write_csv(tmp_path / "odd.csv", {"a,b": np.zeros(1), 'say "hi"': np.ones(1)})
    with open(path, encoding="utf-8", newline="") as handle:
        assert list(csv.reader(handle)) == [["a,b", 'say "hi"'], ["0", "1"]]


def test_a_log_without_rows_is_its_header(tmp_path: Path) -> None:
    path = _flight(np.empty((0, 22))).to_csv(tmp_path / "flight.csv")
    assert path.read_text(encoding="utf-8") == ",".join(_flight(np.empty((0, 22))).columns()) + "\n"


@pytest.mark.parametrize("error", [OSError("disk full"), KeyboardInterrupt()])
def test_a_write_that_fails_half_way_leaves_no_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, error: BaseException,
) -> None:
    import pyarrow.csv

    flight = _flight(np.arange(22.0 * 1000).reshape(1000, 22))
    written = pyarrow.csv.write_csv

    def half_way(table: object, handle: object, **options: object) -> None:
        written(table.slice(0, 500), handle, **options)  # type: ignore[attr-defined]
        raise error

    monkeypatch.setattr(pyarrow.csv, "write_csv", half_way)
    with pytest.raises(type(error)):
        flight.to_csv(tmp_path / "flight.csv")
    assert list(tmp_path.iterdir()) == []  # no flight.csv, no temporary file left

    (tmp_path / "flight.csv").write_text("the old log\n", encoding="utf-8")
    with pytest.raises(type(error)):
        flight.to_csv(tmp_path / "flight.csv")
    assert [path.name for path in tmp_path.iterdir()] == ["flight.csv"]
    assert (tmp_path / "flight.csv").read_text(encoding="utf-8") == "the old log\n"


def test_a_real_flight_reads_back_as_its_table(tmp_path: Path) -> None:
    """The default mission (paper-hurdle, whose log holds -0), and an attitude hold (whose
    position set-point is NaN): the file read back is Flight.table(), bit for bit."""
    mission = qp.fly("paper-hurdle")
    hold = qp.hold_attitude(VEHICLE, [0, 0, -10, 0, 0, 0, 0, 0, 0, 0, 0, 0], [0.1, -0.05, 0], 0.3)
    for name, flight in (("mission", mission.flight), ("hold", hold)):
        written = _table(flight)
        path = flight.to_csv(tmp_path / f"{name}.csv")
        loaded = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        assert loaded.shape == written.shape
        assert _same(loaded, written), name
    mission_table = _table(mission.flight)
    assert np.any((mission_table == 0) & np.signbit(mission_table))  # a -0 was there to keep
    assert np.isnan(_table(hold)).any()  # and a NaN


def test_pandas_reads_the_same_floats(tmp_path: Path) -> None:
    pd = pytest.importorskip("pandas")
    flight = qp.hold_attitude(VEHICLE, [0, 0, -10, 0, 0, 0, 0, 0, 0, 0, 0, 0], [0.1, 0, 0], 0.3)
    version = tuple(int(part) for part in pd.__version__.split(".")[:2])
    # from pandas 3.1 every float_precision is the one exact converter (and the option deprecated)
    exact = {} if version >= (3, 1) else {"float_precision": "round_trip"}
    frame = pd.read_csv(flight.to_csv(tmp_path / "flight.csv"), **exact)
    assert list(frame.columns) == flight.columns()
    assert _same(frame.to_numpy(dtype=np.float64), _table(flight))

"""can_mock's ctypes copy of sim_outcome_t is checked against the C layout when the
library is loaded (sim/world/abi.h); a copy that drifted fails with a message naming it."""

from __future__ import annotations

import ctypes

import pytest

from can_mock.physics import _COutcome, check_layout
from wampaths import load_libwamsim


@pytest.fixture(scope="module")
def lib() -> ctypes.CDLL:
    return load_libwamsim()


def test_the_shipped_copy_matches(lib: ctypes.CDLL) -> None:
    check_layout(lib, _COutcome, "sim_outcome_t")
    assert lib.wamsim_sizeof(b"sim_outcome_t") == ctypes.sizeof(_COutcome)


def test_a_missing_field_is_named_by_size(lib: ctypes.CDLL) -> None:
    class Short(ctypes.Structure):
        _fields_ = _COutcome._fields_[:-1]

    with pytest.raises(RuntimeError, match=r"sim_outcome_t is \d+ bytes, its ctypes copy Short"):
        check_layout(lib, Short, "sim_outcome_t")


def test_swapped_fields_of_one_size_are_named_by_offset(lib: ctypes.CDLL) -> None:
    f = list(_COutcome._fields_)
    f[5], f[6] = f[6], f[5]  # landing_y before landing_x: same size, wrong offsets

    class Swapped(ctypes.Structure):
        _fields_ = f

    with pytest.raises(RuntimeError, match=r"sim_outcome_t\.landing_y: offset \d+ in C"):
        check_layout(lib, Swapped, "sim_outcome_t")


def test_an_unknown_struct_or_field_is_an_error(lib: ctypes.CDLL) -> None:
    with pytest.raises(RuntimeError, match="does not describe"):
        check_layout(lib, _COutcome, "nope_t")

    class Renamed(ctypes.Structure):
        _fields_ = [("finished" if n == "done" else n, t) for n, t in _COutcome._fields_]

    with pytest.raises(RuntimeError, match=r"\.finished: no such field"):
        check_layout(lib, Renamed, "sim_outcome_t")

"""HIL test selection: on vcan directly when the kernel has it, else inside one VM.

Tests marked ``hil_guest`` need a real SocketCAN interface (vcan0). They run
where one exists (a host with vcan, or the VM guest booted by test_vm.py) and
skip elsewhere; test_vm.py boots the VM only when the host has no CAN.
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from can_mock.rig import rt_ctrl_path, sim_lib_path, vcan_ready  # noqa: E402


def pytest_configure(config):
    config.addinivalue_line("markers", "hil_guest: needs a real SocketCAN interface (vcan0); "
                                       "run directly or inside the VM by tests/hil/test_vm.py")
    config.addinivalue_line("markers", "hil_train: an attached training iteration on vcan (about 9 min in the "
                                       "emulated guest): make hil-train, not part of make test")


@pytest.fixture(scope="session")
def vcan():
    if not vcan_ready():
        pytest.skip("no SocketCAN vcan0 here (tests/hil/test_vm.py runs these in a VM)")
    for p in (rt_ctrl_path(), sim_lib_path()):
        if not p.exists():
            pytest.fail(f"{p} missing: run make first")
    return True

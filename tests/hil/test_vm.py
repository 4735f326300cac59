"""Run the vcan HIL tests inside a VM when this kernel has no CAN support.

One VM boot (scripts/vm_run.sh: Debian kernel under QEMU/TCG, host file system
over 9p) runs ``pytest tests/hil -m hil_guest`` in the guest; the guest's junit
XML, its output and every rig's candump capture come back in build/vm/hil-out.
"""

import os
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from can_mock.rig import ROOT, vcan_ready

pytestmark = [pytest.mark.hil, pytest.mark.slow]


@pytest.mark.skipif(os.environ.get("WAM_IN_VM") == "1", reason="already inside the VM")
def test_hil_suite_in_vm():
    if vcan_ready():
        pytest.skip("this kernel has vcan: the hil_guest tests run directly")
    out = Path(os.environ.get("WAM_HIL_OUT", ROOT / "build" / "vm" / "hil-out"))
    if out.exists():
        subprocess.run(["rm", "-rf", str(out)], check=True)
    out.mkdir(parents=True)
    junit = out / "junit.xml"
    # A bound on a VM that hangs, not on a slow one: on a loaded host the emulated guest
    # runs several times slower than idle (the tests count cycles, not seconds).
    tmo = int(os.environ.get("WAM_HIL_VM_TIMEOUT", "5400"))
    cmd = [str(ROOT / "scripts" / "vm_run.sh"), "-o", str(out), "-t", str(tmo), "--",
           "python", "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "hil_guest",
           "-rA", f"--junitxml={junit}", "tests/hil"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=tmo + 60)
    log = proc.stdout[-12000:] + proc.stderr[-3000:]
    assert junit.exists(), f"guest produced no junit (exit {proc.returncode}):\n{log}"
    suite = ET.parse(junit).getroot()
    suite = suite if suite.tag == "testsuite" else suite.find("testsuite")
    tests, fails = int(suite.get("tests")), int(suite.get("failures")) + int(suite.get("errors"))
    skipped = int(suite.get("skipped"))
    assert tests > 0 and skipped == 0, f"guest ran {tests} tests, {skipped} skipped:\n{log}"
    assert fails == 0 and proc.returncode == 0, f"{fails} HIL test(s) failed in the VM:\n{log}"

"""The Python decoders under fuzzing: kept crash inputs replayed, and a short atheris run
per target (`make soak` runs them for 10^6 inputs each, scripts/soak_py.sh)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.fuzz_py.targets import TARGETS, build, seeds

ROOT = Path(__file__).resolve().parents[2]
REGRESSIONS = Path(__file__).with_name("regressions")
# Inputs per target in `make test` (make soak: 10^6 each, scripts/soak_py.sh).
RUNS = 10_000
# Longest input: 128 bytes is up to 11 CAN frames per input for the arm (a longer one only
# repeats frames and slows the run), 4096 for the LCM messages (longer than any valid one
# but a trace, whose seeds are short).
MAX_LEN = {"can_frame": 128}


def test_every_receiver_of_every_type_has_a_target() -> None:
    """lcmtypes/receivers.toml lists who receives what (the generator fails on a type
    nobody receives); each Python pair must have a target with kept inputs, and each C
    pair a libFuzzer target in tests/fuzz/fuzz_recv.c."""
    from wamlcm.wire_layout import LAYOUTS, RECEIVERS

    assert {t for *_, t in RECEIVERS} == set(LAYOUTS)
    c_src = (ROOT / "tests/fuzz/fuzz_recv.c").read_text()
    for receiver, lang, _channel, typ in RECEIVERS:
        if lang == "python":
            name = f"{receiver}.{typ}"
            assert name in TARGETS
            assert callable(build(name)), name
            assert any((REGRESSIONS / name).glob("*")), f"no kept inputs for {name}"
        else:
            assert f"int fuzz_{receiver}__{typ}(" in c_src, f"no C target for {receiver} {typ}"


@pytest.mark.parametrize("target", TARGETS)
def test_kept_inputs_and_seeds_do_not_crash(target: str) -> None:
    one = build(target)
    kept = sorted((REGRESSIONS / target).glob("*"))
    assert kept, f"no kept inputs for {target}"
    for p in kept:
        one(p.read_bytes())
    for s in seeds(target):
        one(s)


def test_kept_inputs_crashed_the_unchecked_decoders() -> None:
    """The 18-byte packets (kept as regressions/*/truncated-18-bytes) are what stopped the
    learner: the generated decoders raise struct.error on them, which the old handlers did
    not catch. Built from the current types, so a new field does not make this vacuous."""
    import struct

    import wamlcm

    from wamlcm import checks as wire
    from tests.fuzz_py.targets import _result, _status

    for cls, msg in ((wamlcm.rollout_result_t, _result()), (wamlcm.controller_status_t, _status())):
        data = msg.encode()[:18]
        with pytest.raises(struct.error):
            cls.decode(data)
        with pytest.raises(wire.BadMessage):
            (wire.decode_result if cls is wamlcm.rollout_result_t else wire.decode_status)(data)


@pytest.mark.slow
@pytest.mark.parametrize("target", TARGETS)
def test_short_fuzz_run(target: str, tmp_path: Path) -> None:
    n = RUNS
    r = subprocess.run([sys.executable, "-m", "tests.fuzz_py.run", target, f"-runs={n}", "-seed=1",
                        f"-max_len={MAX_LEN.get(target, 4096)}",
                        f"-artifact_prefix={tmp_path}/", str(tmp_path / "corpus")],
                       cwd=ROOT, capture_output=True, text=True, timeout=900,
                       env=dict(os.environ, LCM_DEFAULT_URL="memq://"))
    crashes = list(tmp_path.glob("crash-*")) + list(tmp_path.glob("timeout-*"))
    assert r.returncode == 0 and not crashes, (r.stderr[-4000:], crashes)
    done = re.search(r"Done (\d+) runs in (\d+) second", r.stderr)
    assert done and int(done.group(1)) == n, r.stderr[-2000:]
    print(f"fuzz {target}: {done.group(1)} inputs in {done.group(2)} s, 0 crashes")

"""Run one fuzz target under atheris (libFuzzer):

    python -m tests.fuzz_py.run TARGET [libFuzzer flags] [CORPUS_DIR ...]

e.g. `python -m tests.fuzz_py.run pool.rollout_result_t -runs=20000 runs/corpus`. The learner's and
can_mock's modules (and the generated LCM decoders) are instrumented for coverage. The
corpus directories are seeded with valid messages of the target first. A crash (any
exception other than the decoders' own rejections) ends the run with a non-zero status
and the input written where -artifact_prefix says; keep it under
tests/fuzz_py/regressions/<target>/ (test_fuzz_py.py replays those).
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import atheris

# The heavy libraries are imported first, uninstrumented (instrumenting scipy takes minutes);
# only the project's modules and the generated LCM decoders get coverage feedback.
import numpy  # noqa: E402,F401
import scipy.linalg  # noqa: E402,F401
import scipy.optimize  # noqa: E402,F401
import can  # noqa: E402,F401
import lcm  # noqa: E402,F401

with atheris.instrument_imports(include=["wamlcm", "learner", "can_mock"]):
    import wamlcm  # noqa: F401  (the generated decoders)
    import wamlcm.wire  # noqa: F401  (the layout check generated from lcmtypes/)
    import wamlcm.checks  # noqa: F401
    import learner.wam.pool.workers  # noqa: F401
    import learner.wam.pool.observer  # noqa: F401
    import learner.wam.play.play  # noqa: F401
    import can_mock.protocol  # noqa: F401
    import can_mock.arm  # noqa: F401
    import can_mock.outcome  # noqa: F401

from tests.fuzz_py.targets import TARGETS, build, seeds  # noqa: E402


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1] not in TARGETS:
        sys.exit(f"usage: python -m tests.fuzz_py.run {{{','.join(TARGETS)}}} [libFuzzer flags] [corpus dirs]")
    name = sys.argv[1]
    rest = sys.argv[2:]
    for d in (a for a in rest if not a.startswith("-")):
        Path(d).mkdir(parents=True, exist_ok=True)
        for s in seeds(name):
            (Path(d) / f"seed-{hashlib.sha1(s).hexdigest()[:12]}").write_bytes(s)
    one = build(name)
    atheris.Setup([sys.argv[0], *rest], one)
    atheris.Fuzz()


if __name__ == "__main__":
    main()

"""learner.blas: the learner pins BLAS threads (one by default, $WAM_BLAS_THREADS)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from threadpoolctl import threadpool_info

from learner import blas, cli


def _blas_threads() -> set[int]:
    return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


def test_pin_limits_loaded_blas_and_children(monkeypatch: pytest.MonkeyPatch) -> None:
    import numpy  # noqa: F401  (BLAS loaded before pinning, as in a script)

    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "WAM_BLAS_THREADS"):
        monkeypatch.delenv(var, raising=False)
    assert blas.pin_blas_threads() == 1
    assert _blas_threads() == {1}
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
    child = subprocess.run([sys.executable, "-c", "import numpy; from threadpoolctl import threadpool_info; "
                            "print({i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas'})"],
                           capture_output=True, text=True, check=True)
    assert child.stdout.strip() == "{1}"


def test_env_sets_count_and_bad_value_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("WAM_BLAS_THREADS", "2")
    assert blas.blas_threads() == 2
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv("WAM_BLAS_THREADS", bad)
        with pytest.raises(ValueError, match="WAM_BLAS_THREADS"):
            blas.blas_threads()


def test_cli_pins_before_parsing(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []
    monkeypatch.setattr(cli, "pin_blas_threads", lambda: calls.append(1) or 1)
    with pytest.raises(SystemExit):
        cli.main(["--version"])
    assert calls == [1]

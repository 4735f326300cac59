"""The run store's results table re-types rollout_result_t: its columns are pinned to
the LCM type (lcmtypes/rollout_result_t.lcm and the generated wamlcm binding), names
and SQL types, so a field added to or retyped in the message cannot be lost silently."""

from __future__ import annotations

import re
import sqlite3
from pathlib import Path

import wamlcm

from learner.wam.store.store import RESULT_FIELDS, RunStore

ROOT = Path(__file__).resolve().parents[2]
SQL_TYPE = {"boolean": "INTEGER", "int8_t": "INTEGER", "int16_t": "INTEGER", "int32_t": "INTEGER",
            "int64_t": "INTEGER", "float": "REAL", "double": "REAL", "string": "TEXT"}
# The publish time; the run's session; the key, stored as sample_id; the send's token,
# checked on arrival against the sample as sent (learner/wam/pool/dispatch.py), no part of the
# outcome and of no use once the result is accepted.
NOT_STORED = {"utime", "session", "sample_id", "token"}
# The contextual strike's report (issue 16): not results columns; a contextual run keeps it
# in its own table (learner/wam/store/context_store.py, `contexts`).
CONTEXT_FIELDS = ("context_status", "t_estimate", "n_context_used", "context_used")
NOT_STORED |= set(CONTEXT_FIELDS)


def _lcm_fields() -> list[tuple[str, str]]:
    text = (ROOT / "lcmtypes" / "rollout_result_t.lcm").read_text()
    body = text[text.index("{") + 1:text.rindex("}")]
    body = re.sub(r"//[^\n]*", "", body)
    return [(t, n) for t, n in re.findall(r"^\s*(\w+)\s+(\w+)\s*(?:\[\w+\])*\s*;", body, re.M) if t != "const"]


def test_the_binding_is_the_lcm_file() -> None:
    assert list(wamlcm.rollout_result_t.__slots__) == [n for _, n in _lcm_fields()]


def test_outcome_fields_are_the_messages_after_its_reason() -> None:
    names = [n for _, n in _lcm_fields()]
    assert RESULT_FIELDS == tuple(names[names.index("reason") + 1:names.index(CONTEXT_FIELDS[0])])
    assert tuple(names[names.index(CONTEXT_FIELDS[0]):]) == CONTEXT_FIELDS


def test_every_field_has_a_column_of_its_type(tmp_path: Path) -> None:
    RunStore(tmp_path / "run.sqlite").close()
    con = sqlite3.connect(tmp_path / "run.sqlite")
    cols = {r[1]: r[2] for r in con.execute("PRAGMA table_info(results)")}
    con.close()
    for t, n in _lcm_fields():
        if n in NOT_STORED:
            continue
        assert n in cols, f"rollout_result_t.{n} has no column in results"
        assert cols[n] == SQL_TYPE[t], f"rollout_result_t.{n} is {t}, its column {cols[n]}"
    assert cols["sample_id"] == "INTEGER"

"""Compact tick records (ticks.jsonl): only what changed is written; merging gives back every tick."""
from __future__ import annotations

import json

from mission.runfolder import TickDelta, merge_ticks


def _full(tick: int, t: float, status: dict, bb: dict, branch: str) -> dict:
    return {"t": t, "tick": tick, "active_branch": branch, "status": status, "blackboard": bb}


def test_compact_records_merge_back_to_every_full_record():
    records = [
        _full(1, 0.1, {"a": "SUCCESS", "b": "RUNNING", "c": "INVALID"}, {"pose": [0, 0, 0], "lost": False}, "x"),
        _full(2, 0.2, {"a": "SUCCESS", "b": "RUNNING", "c": "INVALID"}, {"pose": [0, 0, 0], "lost": False}, "x"),
        _full(3, 0.3, {"a": "SUCCESS", "b": "FAILURE", "c": "RUNNING"}, {"pose": [1, 0, 0], "lost": False}, "y"),
        _full(4, 0.4, {"a": "FAILURE", "b": "FAILURE", "c": "RUNNING"}, {"pose": [1, 0, 0], "lost": True}, "y"),
    ]
    delta = TickDelta()
    lines = [json.dumps(delta.compact(r)) for r in records]
    compact = [json.loads(x) for x in lines]
    assert compact[0] == json.loads(json.dumps(records[0]))  # the first record is complete
    assert compact[1] == {"t": 0.2, "tick": 2}  # nothing changed: time and tick only
    assert compact[2]["status"] == {"b": "FAILURE", "c": "RUNNING"} and compact[2]["active_branch"] == "y"
    assert compact[3] == {"t": 0.4, "tick": 4, "status": {"a": "FAILURE"}, "blackboard": {"lost": True}}
    state: dict = {}
    for full, record in zip(records, compact):
        state = merge_ticks(state, record)
        assert state == json.loads(json.dumps(full))


def test_full_records_still_merge_as_themselves():
    a = _full(1, 0.1, {"a": "SUCCESS"}, {"lost": False}, "x")
    b = _full(2, 0.2, {"a": "RUNNING"}, {"lost": True}, "y")
    assert merge_ticks(merge_ticks({}, a), b) == b

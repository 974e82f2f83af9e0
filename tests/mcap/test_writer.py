"""The MCAP sink and the fan-out: failures are reported, never raised into the run."""
from __future__ import annotations

import builtins

import pytest

from mission.mcap import cdr
from mission.mcap import topics as T
from mission.mcap import writer as W


class Broken:
    def __init__(self):
        self.closed = False

    def add_channel(self, topic):
        pass

    def write(self, topic, ns, data):
        raise OSError("No space left on device")

    def close(self):
        self.closed = True


class Keep:
    def __init__(self):
        self.got = []

    def add_channel(self, topic):
        self.got.append(("channel", topic.name))

    def write(self, topic, ns, data):
        self.got.append((topic.name, ns, data))

    def close(self):
        self.got.append("closed")


def test_a_failing_sink_is_dropped_and_reported_the_others_go_on():
    keep, broken = Keep(), Broken()
    out = W.Fanout([broken, keep])
    out.publish(T.CLOCK, 0.5, cdr.clock(0.5))
    out.publish(T.CLOCK, 1.0, cdr.clock(1.0))
    assert out.sinks == [keep]
    assert len(out.errors) == 1 and "No space left on device" in out.errors[0]
    assert [g[1] for g in keep.got if isinstance(g, tuple) and g[0] == "/clock"] == [500_000_000, 1_000_000_000]
    out.close()
    assert keep.got[-1] == "closed" and not broken.closed  # (dropped sinks are not touched again)


def test_log_times_never_go_back_and_dicts_are_encoded():
    keep = Keep()
    out = W.Fanout([keep])
    out.publish(T.EVENTS, 2.0, {"data": "late"})
    out.publish(T.EVENTS, 1.0, cdr.string("earlier"))
    (_, a, da), (_, b, db) = [g for g in keep.got if isinstance(g, tuple) and g[0] == "/cone_mission/events"]
    assert a == b == 2_000_000_000
    assert da == cdr.string("late") and db == cdr.string("earlier")
    with pytest.raises(ValueError, match="finite"):
        out.publish(T.EVENTS, float("nan"), {"data": "x"})


def test_mcap_sink_rejects_unknown_compression(tmp_path):
    with pytest.raises(ValueError, match="compression"):
        W.McapSink(tmp_path / "x.mcap", compression="gzip")


def test_missing_packages_say_how_to_install(monkeypatch, tmp_path):
    real_import = builtins.__import__

    def no_mcap(name, *args, **kwargs):
        if name.startswith("mcap"):
            raise ImportError(f"No module named '{name}'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_mcap)
    with pytest.raises(W.McapUnavailable, match="--no-mcap"):
        W.McapSink(tmp_path / "run.mcap")
    with pytest.raises(W.McapUnavailable, match="mcap-ros2-support"):
        W.Encoder().encode("std_msgs/msg/String", {"data": "x"})


def test_sink_writes_a_readable_file_with_statistics(tmp_path):
    from mcap.reader import make_reader

    sink = W.McapSink(tmp_path / "x.mcap", compression="lz4")
    out = W.Fanout([sink])
    for i in range(3):
        out.publish(T.CLOCK, i * 0.05, cdr.clock(i * 0.05))
    out.close()
    out.close()  # idempotent
    with open(tmp_path / "x.mcap", "rb") as f:
        s = make_reader(f).get_summary()
    assert s.statistics.message_count == 3
    assert s.statistics.message_end_time == 100_000_000
    assert sink.counts == {"/clock": 3}

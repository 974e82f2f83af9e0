"""`cone-mission sim --live`: a WebSocket client on 127.0.0.1 sees every channel advertised, gets
at least one message on each, and the server stops with the run (issue 15's Done-when)."""
from __future__ import annotations

import asyncio
import json
import re
import struct
import subprocess
import sys
import time

import pytest

from tests.conftest import ROOT

websockets = pytest.importorskip("websockets")
pytest.importorskip("foxglove")

SIM_S = 12.0


def short_scenario(tmp_path):
    import dataclasses

    from mission.scenario import default_scenario, scenario_to_yaml

    path = tmp_path / "short.yaml"
    path.write_text(scenario_to_yaml(dataclasses.replace(default_scenario(), time_limit=SIM_S), map_abs=True))
    return path


async def watch(url: str, proc: subprocess.Popen, limit_s: float = 60.0) -> tuple[dict, dict, bool]:
    """Subscribe to every advertised channel; count binary messages per topic until the server
    goes away. Returns (advertised topic -> schema name, topic -> count, closed by the server)."""
    advertised: dict[int, dict] = {}
    counts: dict[str, int] = {}
    subs: dict[int, str] = {}
    closed = False
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"]) as ws:
        end = time.monotonic() + limit_s
        try:
            while time.monotonic() < end:
                msg = await asyncio.wait_for(ws.recv(), timeout=limit_s)
                if isinstance(msg, str):
                    op = json.loads(msg)
                    if op.get("op") == "advertise":
                        new = [c for c in op["channels"] if c["id"] not in advertised]
                        advertised.update({c["id"]: c for c in new})
                        start = len(subs)
                        subscribe = [{"id": start + i, "channelId": c["id"]} for i, c in enumerate(new)]
                        subs.update({s["id"]: advertised[s["channelId"]]["topic"] for s in subscribe})
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscribe}))
                elif msg[0] == 1:  # message data: opcode, subscription id, log time, payload
                    (sub_id,) = struct.unpack_from("<I", msg, 1)
                    topic = subs[sub_id]
                    counts[topic] = counts.get(topic, 0) + 1
        except websockets.ConnectionClosed:
            closed = True
    return {c["topic"]: (c["schemaName"], c["encoding"], c["schemaEncoding"]) for c in advertised.values()}, counts, closed


def test_live_view_serves_every_channel_and_stops_with_the_run(tmp_path):
    scenario = short_scenario(tmp_path)
    proc = subprocess.Popen([sys.executable, "-m", "mission.cli", "sim", str(scenario), "--live", "--port", "0",
                             "--realtime", "5", "--quiet", "--out", str(tmp_path / "run")],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        seen = ""
        m = None
        for _ in range(5):  # the run folder's line comes first, then the live view's
            line = proc.stderr.readline()
            seen += line
            m = re.search(r"live view: (ws://127\.0\.0\.1:(\d+))", line)
            if m or not line:
                break
        assert m, seen
        advertised, counts, closed = asyncio.run(watch(m.group(1), proc))
        rc = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert rc in (0, 1), proc.stderr.read()
    from mission.mcap import topics as T

    expected = {t.name: t.type for t in T.ALL if t not in T.CAMERA_TOPICS}
    assert {k: v[0] for k, v in advertised.items()} == expected
    assert all(v[1:] == ("cdr", "ros2msg") for v in advertised.values())
    assert set(counts) == set(expected), set(expected) - set(counts)
    assert counts["/clock"] > 10
    assert closed, "the server closes the connection when the run ends"
    port = int(m.group(2))

    async def refused():
        with pytest.raises(OSError):
            async with websockets.connect(f"ws://127.0.0.1:{port}", open_timeout=2):
                pass
    asyncio.run(refused())
    assert (tmp_path / "run" / "run.mcap").is_file()  # the file is written beside the live view


def test_port_needs_live_and_a_taken_port_is_one_clear_error(tmp_path):
    done = subprocess.run([sys.executable, "-m", "mission.cli", "sim", "--port", "9"], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "--port needs --live" in done.stderr
    from mission.mcap.live import LiveSink, LiveUnavailable

    first = LiveSink([], port=0)
    try:
        with pytest.raises(LiveUnavailable, match="cannot serve"):
            LiveSink([], port=first.port)
        done = subprocess.run([sys.executable, "-m", "mission.cli", "sim", "--live", "--port", str(first.port),
                               "--out", str(tmp_path / "r")], cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and "cannot serve" in done.stderr and "Traceback" not in done.stderr
    finally:
        first.close()

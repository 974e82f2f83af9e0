"""The live view: a run's channels served to the Foxglove app over its WebSocket protocol.

:class:`LiveSink` is a sink of :class:`mission.mcap.sim_record.SimRecording` beside run.mcap:
the same topics, ``ros2msg`` schemas and CDR bytes, on a ``foxglove-sdk`` WebSocket server
bound to 127.0.0.1 by default (nothing leaves the machine unless another host is asked for).
Every channel of the run is advertised when the server starts; a client that subscribes
late still gets the latched topics (``/map``, ``/tf_static``, the cones, the last
``/amcl_pose``) re-sent on subscription, as a transient-local subscriber would. The server's
time follows ``/clock`` (the Time capability), so the app's clock shows sim time. The server
stops when the run ends (:meth:`close`).

``foxglove-sdk`` is the optional ``live`` extra: without it :class:`LiveUnavailable` says how
to install it.
"""
from __future__ import annotations

import threading
from typing import Iterable, Optional

from mission.mcap import schemas
from mission.mcap.topics import CLOCK, Topic

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


class LiveUnavailable(RuntimeError):
    """foxglove-sdk is not installed, or the server could not start."""


class LiveSink:
    """A Foxglove WebSocket server carrying the run's channels (see module doc).

    port: TCP port (0 = any free one; :attr:`port` tells which).
    """

    def __init__(self, topics: Iterable[Topic], host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 name: str = "cone-mission sim"):
        try:
            import foxglove
            from foxglove.websocket import Capability, ServerListener
        except ImportError as err:
            raise LiveUnavailable(f"--live needs the foxglove-sdk package ({err}): "
                                  "pip install 'cone-mission[live]' (or foxglove-sdk)") from None
        self._foxglove = foxglove
        self._ctx = foxglove.Context()
        self._channels: dict = {}
        self._latched: dict[str, tuple[int, bytes]] = {}
        self._lock = threading.Lock()
        for t in topics:
            self.add_channel(t)
        try:
            self._server = foxglove.start_server(name=name, host=host, port=int(port), context=self._ctx,
                                                 capabilities=[Capability.Time],
                                                 server_listener=_resend_latched(ServerListener, self))
        except Exception as err:  # noqa: BLE001 - e.g. the port is taken: one clear message
            raise LiveUnavailable(f"--live: cannot serve on {host}:{port}: {err}") from None
        self.host = host
        self.port = int(self._server.port)
        self._stopped = False

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    # -- the sink -------------------------------------------------------------------------
    def add_channel(self, topic: Topic) -> None:
        if topic.name in self._channels:
            return
        fg = self._foxglove
        schema = fg.Schema(name=topic.type, encoding="ros2msg",
                           data=schemas.schema_text(topic.type).encode("utf-8"))
        self._channels[topic.name] = fg.Channel(
            topic.name, schema=schema, message_encoding="cdr", context=self._ctx,
            metadata={"offered_qos_profiles": topic.qos.yaml(), "topic_type_hash": schemas.type_hash(topic.type)})

    def write(self, topic: Topic, log_time_ns: int, data: bytes) -> None:
        ch = self._channels.get(topic.name)
        if ch is None:
            self.add_channel(topic)
            ch = self._channels[topic.name]
        if topic.qos.latched:
            with self._lock:
                self._latched[topic.name] = (log_time_ns, data)
        ch.log(data, log_time=log_time_ns)
        if topic.name == CLOCK.name:
            self._server.broadcast_time(log_time_ns)

    def close(self) -> None:
        if not self._stopped:
            self._stopped = True
            self._server.stop()

    def resend_latched(self, channel) -> None:
        """A client subscribed to ``channel``: send it the latched message again."""
        with self._lock:
            latched = self._latched.get(channel.topic)
        if latched is not None:
            ch = self._channels.get(channel.topic)
            if ch is not None:
                ch.log(latched[1], log_time=latched[0])


def _resend_latched(base, sink: LiveSink):
    """A foxglove ServerListener that re-sends latched messages on subscription (called on the
    server's thread)."""

    class Listener(base):
        def on_subscribe(self, client, channel) -> None:
            sink.resend_latched(channel)

    return Listener()


def live_topics(camera: Optional[str]) -> list[Topic]:
    """The channels a run serves: every recorded topic, the camera's only with images."""
    from mission.mcap import topics as T

    return [t for t in T.ALL if camera == "rendered" or t not in T.CAMERA_TOPICS]

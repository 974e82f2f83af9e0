"""CDR encoding of ROS 2 messages and the MCAP file that holds them (rosbag2's layout).

:class:`Encoder` turns a message given as nested dicts / objects (field names as in the
``.msg``; unset fields take their defaults) into CDR bytes with mcap-ros2-support's encoder
for the shipped schema (:mod:`mission.mcap.schemas`). :class:`McapSink` writes an MCAP file
with the ``ros2`` profile as rosbag2's MCAP storage plugin does: one Schema per type (encoding
``ros2msg``, name ``pkg/msg/Type``), one Channel per topic (message encoding ``cdr``, metadata
``offered_qos_profiles`` and ``topic_type_hash``), messages with log time = publish time
(nanoseconds), zstd-compressed chunks, the summary with statistics, and a ``rosbag2``
metadata record with ``ROS_DISTRO``. A sink is anything with ``add_channel``/``write``/
``close``: :class:`Fanout` encodes once and hands the bytes to several (the file, the live
view).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, Optional, Protocol, Union

from mission.mcap import schemas
from mission.mcap.topics import Topic

ROS_DISTRO = "jazzy"


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("cone-mission")
    except Exception:  # noqa: BLE001 - running from a checkout that is not installed
        return "dev"


class McapUnavailable(RuntimeError):
    """mcap / mcap-ros2-support are not installed."""


def _ros2_encoders(type_name: str, text: str) -> Dict[str, Callable[[Any], bytes]]:
    try:
        from mcap_ros2._dynamic import serialize_dynamic
    except ImportError as err:
        raise McapUnavailable(
            f"run.mcap needs the mcap and mcap-ros2-support packages ({err}): "
            "pip install mcap mcap-ros2-support, or run with --no-mcap") from None
    return serialize_dynamic(type_name, text)


class Encoder:
    """CDR encoders per message type, built once from the shipped schemas."""

    def __init__(self) -> None:
        self._enc: Dict[str, Callable[[Any], bytes]] = {}

    def encode(self, type_name: str, message: Any) -> bytes:
        enc = self._enc.get(type_name)
        if enc is None:
            enc = _ros2_encoders(type_name, schemas.schema_text(type_name))[type_name]
            self._enc[type_name] = enc
        return enc(message)


def time_ns(t: float) -> int:
    """Sim seconds -> integer nanoseconds (log times and stamps)."""
    return int(round(float(t) * 1e9))


def stamp(t: float) -> dict:
    """builtin_interfaces/Time of ``t`` sim seconds (non-negative)."""
    ns = max(0, time_ns(t))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


class Sink(Protocol):
    def add_channel(self, topic: Topic) -> None: ...

    def write(self, topic: Topic, log_time_ns: int, data: bytes) -> None: ...

    def close(self) -> None: ...


class McapSink:
    """An MCAP file of ROS 2 CDR messages as rosbag2 writes it (see module doc).

    chunk_size: bytes of messages per compressed chunk; compression: "zstd", "lz4" or "none".
    """

    def __init__(self, path: Union[str, Path], compression: str = "zstd", chunk_size: int = 1 << 20):
        try:
            from mcap.writer import CompressionType, Writer
        except ImportError as err:
            raise McapUnavailable(f"run.mcap needs the mcap package ({err}): pip install mcap, "
                                  "or run with --no-mcap") from None
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in kinds:
            raise ValueError(f"compression must be one of {sorted(kinds)}, got {compression!r}")
        self.path = Path(path)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=kinds[compression])
        self._writer.start(profile="ros2", library=f"cone-mission {_version()}")
        self._schemas: Dict[str, int] = {}
        self._channels: Dict[str, int] = {}
        self.counts: Dict[str, int] = {}
        self._closed = False

    def add_channel(self, topic: Topic) -> None:
        if topic.name in self._channels:
            return
        sid = self._schemas.get(topic.type)
        if sid is None:
            sid = self._writer.register_schema(name=topic.type, encoding="ros2msg",
                                               data=schemas.schema_text(topic.type).encode("utf-8"))
            self._schemas[topic.type] = sid
        self._channels[topic.name] = self._writer.register_channel(
            topic=topic.name, message_encoding="cdr", schema_id=sid,
            metadata={"offered_qos_profiles": topic.qos.yaml(),
                      "topic_type_hash": schemas.type_hash(topic.type)})
        self.counts.setdefault(topic.name, 0)

    def write(self, topic: Topic, log_time_ns: int, data: bytes) -> None:
        cid = self._channels.get(topic.name)
        if cid is None:
            self.add_channel(topic)
            cid = self._channels[topic.name]
        self._writer.add_message(channel_id=cid, log_time=log_time_ns, publish_time=log_time_ns,
                                 data=data, sequence=self.counts[topic.name])
        self.counts[topic.name] += 1

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.add_metadata("rosbag2", {"ROS_DISTRO": ROS_DISTRO})
            self._writer.finish()
        finally:
            self._file.close()


class Fanout:
    """Encodes each message once and hands it to every sink; log times must not go back.

    A sink that raises is dropped (with its error kept in ``errors``): a failing live view or
    a full disk never stops the mission.
    """

    def __init__(self, sinks: Iterable[Sink], encoder: Optional[Encoder] = None):
        self.sinks = list(sinks)
        self.encoder = encoder or Encoder()
        self.errors: list[str] = []
        self._declared: set[str] = set()
        self.last_ns = 0

    def _each(self, fn: Callable[[Sink], None]) -> None:
        for sink in list(self.sinks):
            try:
                fn(sink)
            except Exception as err:  # noqa: BLE001 - a recording failure is reported, not fatal
                self._drop(sink, err)

    def declare(self, topic: Topic) -> None:
        if topic.name not in self._declared:
            self._declared.add(topic.name)
            self._each(lambda s: s.add_channel(topic))

    def publish(self, topic: Topic, t: float, message: Any) -> bytes:
        """Write ``message`` for ``topic`` at sim time ``t`` (s) to every sink: CDR bytes as they
        are (mission.mcap.cdr), anything else encoded by :class:`Encoder`."""
        if not self.sinks:
            return b""
        if not math.isfinite(t):
            raise ValueError(f"log time must be finite, got {t}")
        ns = max(time_ns(t), self.last_ns)
        self.last_ns = ns
        if topic.name not in self._declared:
            self.declare(topic)
        data = message if isinstance(message, bytes) else self.encoder.encode(topic.type, message)
        for sink in self.sinks:
            try:
                sink.write(topic, ns, data)
            except Exception as err:  # noqa: BLE001 - a recording failure is reported, not fatal
                self._drop(sink, err)
        return data

    def _drop(self, sink: Sink, err: Exception) -> None:
        self.errors.append(f"{type(sink).__name__}: {type(err).__name__}: {err}")
        self.sinks = [s for s in self.sinks if s is not sink]

    def close(self) -> None:
        self._each(lambda s: s.close())

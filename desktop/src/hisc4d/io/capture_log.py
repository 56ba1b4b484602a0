"""Writes a capture log as the device's capture daemon does (common/README.md): the same channels and types, so
that a simulated or converted capture and a real one are read by the same code."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import lcm

from hisc4d.errors import file_error
from hisc4d.msgs import (
    CHANNEL_MOCAP,
    CHANNEL_OUSTER_IMU,
    CHANNEL_OUSTER_LIDAR,
    CHANNEL_OUSTER_METADATA,
    mocap_datagram_t,
    raw_packet_t,
    sensor_metadata_t,
)


class CaptureLogWriter:
    """One LCM event log; every message carries host receive times (monotonic and realtime, ns) and a
    per-stream sequence number, like the daemon's."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self._log = lcm.EventLog(str(self.path), "w", overwrite=True)
        except OSError as exc:
            raise file_error(self.path, f"cannot be written ({exc})") from None
        self._seq: defaultdict[str, int] = defaultdict(int)

    def _write(self, channel: str, host_real_ns: int, data: bytes) -> None:
        self._log.write_event(host_real_ns // 1000, channel, data)

    def metadata(self, json_text: str, host_mono_ns: int, host_real_ns: int, serial: str = "",
                 init_id: int = -1, sensor: str = "ouster") -> None:
        m = sensor_metadata_t()
        m.host_mono_ns, m.host_real_ns = host_mono_ns, host_real_ns
        m.sensor, m.serial, m.init_id, m.json = sensor, serial, init_id, json_text
        self._write(CHANNEL_OUSTER_METADATA, host_real_ns, m.encode())

    def raw_packet(self, channel: str, payload: bytes, port: int, host_mono_ns: int, host_real_ns: int,
                   source: str) -> None:
        m = raw_packet_t()
        m.host_mono_ns, m.host_real_ns = host_mono_ns, host_real_ns
        m.seq = self._seq[channel]
        self._seq[channel] += 1
        m.port, m.source = port, source
        m.data, m.nbytes = payload, len(payload)
        self._write(channel, host_real_ns, m.encode())

    def lidar(self, payload: bytes, port: int, host_mono_ns: int, host_real_ns: int,
              source: str = "169.254.0.2:7502") -> None:
        self.raw_packet(CHANNEL_OUSTER_LIDAR, payload, port, host_mono_ns, host_real_ns, source)

    def imu(self, payload: bytes, port: int, host_mono_ns: int, host_real_ns: int,
            source: str = "169.254.0.2:7503") -> None:
        self.raw_packet(CHANNEL_OUSTER_IMU, payload, port, host_mono_ns, host_real_ns, source)

    def mocap(self, payload: bytes, port: int, host_mono_ns: int, host_real_ns: int, avatar_index: int,
              avatar_name: str, frame_index: int, source: str = "192.168.1.20:60000") -> None:
        m = mocap_datagram_t()
        m.host_mono_ns, m.host_real_ns = host_mono_ns, host_real_ns
        key = f"{CHANNEL_MOCAP}/{avatar_index}"
        m.seq = self._seq[key]
        self._seq[key] += 1
        m.port, m.source = port, source
        m.avatar_index, m.avatar_name, m.frame_index = avatar_index, avatar_name, frame_index
        m.data, m.nbytes = payload, len(payload)
        self._write(CHANNEL_MOCAP, host_real_ns, m.encode())

    def close(self) -> None:
        self._log.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

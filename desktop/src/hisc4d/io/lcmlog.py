"""Events of an LCM event log (the device's capture format), with a clear message where a log is damaged."""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import lcm

from hisc4d.errors import file_error


@dataclass(frozen=True)
class LogEvent:
    eventnum: int
    timestamp_us: int  # the logger's receive time
    channel: str
    data: bytes


class LcmLogReader:
    """Iterates events; after the last whole event, a damaged tail is reported in `damage` (nothing is lost)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise file_error(self.path, "no such LCM log")
        try:
            self._log = lcm.EventLog(str(self.path), "r")
        except OSError as exc:
            raise file_error(self.path, f"cannot be opened as an LCM log ({exc})") from None
        self.size = os.path.getsize(self.path)
        self.events_read = 0
        self.damage: str | None = None

    def __iter__(self) -> Iterator[LogEvent]:
        last_end = 0
        while True:
            try:
                ev = self._log.read_next_event()
            except (OSError, ValueError) as exc:
                self.damage = f"{self.path}: damaged after event {self.events_read} ({exc})"
                break
            if ev is None:
                break
            self.events_read += 1
            last_end = self._log.tell()
            yield LogEvent(ev.eventnum, ev.timestamp, ev.channel, ev.data)
        if last_end < self.size and self.damage is None:
            self.damage = (
                f"{self.path}: truncated or damaged after event {self.events_read} "
                f"(byte {last_end} of {self.size}); the events before it were read"
            )

    def close(self) -> None:
        self._log.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

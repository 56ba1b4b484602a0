"""An Ouster sensor's HTTP API (firmware 3.x, /api/v1) on 127.0.0.1, answering from a real metadata file, for the
capture daemon's tests and for rehearsals without a sensor.

Endpoints, as the sensor documents them (https://static.ouster.dev/sensor-docs, "HTTP API Reference Guide"):
GET /api/v1/sensor/metadata (the whole metadata), GET /api/v1/sensor/metadata/<section> (sensor_info,
lidar_data_format, beam_intrinsics, imu_intrinsics, lidar_intrinsics, calibration_status), GET /api/v1/sensor/config,
POST /api/v1/sensor/config (a JSON object of parameters; the sensor reinitializes: a new initialization_id, and
sensor_info.status reads INITIALIZING for the next `initializing_polls` metadata requests; 204 No Content) and
GET /api/v1/system/firmware.

Faults for the tests: `fail_first` answers that many requests with 503, `hang_first` leaves that many unanswered
(the connection stays open until `hang_s` passes or the emulator stops), `hang_all` leaves every request unanswered.
Every request is recorded in `requests`, every configuration POSTed in `configs`.

    python tests/ouster_http_emulator.py --metadata common/config/ouster_os1_128.json --port 18080
"""

from __future__ import annotations

import argparse
import copy
import json
import threading
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

SECTIONS = ("sensor_info", "lidar_data_format", "beam_intrinsics", "imu_intrinsics", "lidar_intrinsics",
            "calibration_status")
# What POST /api/v1/sensor/config may set; the sensor refuses other names with 400.
CONFIG_KEYS = {"lidar_mode", "udp_dest", "udp_ip", "udp_port_lidar", "udp_port_imu", "udp_profile_lidar",
               "udp_profile_imu", "operating_mode", "azimuth_window", "timestamp_mode", "multipurpose_io_mode",
               "phase_lock_enable", "phase_lock_offset", "signal_multiplier", "columns_per_packet",
               "sync_pulse_in_polarity", "sync_pulse_out_angle", "sync_pulse_out_frequency",
               "sync_pulse_out_polarity", "sync_pulse_out_pulse_width", "nmea_baud_rate", "nmea_ignore_valid_char",
               "nmea_in_polarity", "nmea_leap_seconds", "auto_start_flag"}
LIDAR_MODES = {"512x10", "512x20", "1024x10", "1024x20", "2048x10", "4096x5"}


@dataclass(frozen=True)
class Request:
    method: str
    path: str
    body: bytes
    answered: int | None  # HTTP status, None when it was left hanging


class OusterEmulator:
    """The emulated sensor; `start()` serves it on a free port of 127.0.0.1 (`url`), `stop()` ends it."""

    def __init__(self, metadata_path: str | Path, port: int = 0, initializing_polls: int = 1):
        self.metadata_path = Path(metadata_path)
        self.metadata = json.loads(self.metadata_path.read_text())
        if "sensor_info" not in self.metadata or "config_params" not in self.metadata:
            raise ValueError(f"{self.metadata_path}: not firmware 3.x metadata (no sensor_info / config_params)")
        self.metadata["sensor_info"]["status"] = "RUNNING"
        self.initializing_polls = initializing_polls
        self.fail_first = 0
        self.hang_first = 0
        self.hang_all = False
        self.hang_s = 30.0
        self.requests: list[Request] = []
        self.configs: list[dict] = []
        self._initializing_left = 0
        self._lock = threading.Lock()
        self._release = threading.Event()
        self._server = ThreadingHTTPServer(("127.0.0.1", port), self._handler())
        self._server.daemon_threads = True
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return self._server.server_address[1]

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> OusterEmulator:
        self._thread = threading.Thread(target=self._server.serve_forever, name="ouster-http", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._release.set()
        self._server.shutdown()
        self._server.server_close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def metadata_text(self) -> str:
        with self._lock:
            return json.dumps(self.metadata, indent=4)

    def paths(self, method: str | None = None) -> list[str]:
        return [r.path for r in self.requests if method is None or r.method == method]

    # What the sensor does with each request; (status, JSON body or None).
    def _answer(self, method: str, path: str, body: bytes) -> tuple[int, object | None]:
        path = path.split("?", 1)[0].rstrip("/")
        with self._lock:
            if method == "GET" and path == "/api/v1/sensor/metadata":
                return HTTPStatus.OK, self._current_metadata()
            if method == "GET" and path.startswith("/api/v1/sensor/metadata/"):
                section = path.rsplit("/", 1)[1]
                if section not in SECTIONS or section not in self.metadata:
                    return HTTPStatus.NOT_FOUND, {"error": f"no metadata section {section!r}"}
                return HTTPStatus.OK, self._current_metadata()[section]
            if method == "GET" and path == "/api/v1/sensor/config":
                return HTTPStatus.OK, self.metadata["config_params"]
            if method == "POST" and path == "/api/v1/sensor/config":
                return self._configure(body)
            if method == "GET" and path == "/api/v1/system/firmware":
                return HTTPStatus.OK, {"fw": self.metadata["sensor_info"].get("image_rev", "")}
        return HTTPStatus.NOT_FOUND, {"error": f"no endpoint {method} {path}"}

    def _current_metadata(self) -> dict:
        m = copy.deepcopy(self.metadata)
        if self._initializing_left > 0:
            self._initializing_left -= 1
            m["sensor_info"]["status"] = "INITIALIZING"
        return m

    def _configure(self, body: bytes) -> tuple[int, object | None]:
        try:
            params = json.loads(body)
        except ValueError as exc:
            return HTTPStatus.BAD_REQUEST, {"error": f"body is not JSON ({exc})"}
        if not isinstance(params, dict):
            return HTTPStatus.BAD_REQUEST, {"error": "body must be a JSON object"}
        unknown = sorted(set(params) - CONFIG_KEYS)
        if unknown:
            return HTTPStatus.BAD_REQUEST, {"error": f"unknown config parameter {unknown[0]!r}"}
        mode = params.get("lidar_mode")
        if mode is not None and mode not in LIDAR_MODES:
            return HTTPStatus.BAD_REQUEST, {"error": f"invalid lidar_mode {mode!r}"}
        self.configs.append(params)
        self.metadata["config_params"].update(params)
        if mode is not None:
            self.metadata["lidar_data_format"]["columns_per_frame"] = int(mode.split("x")[0])
            self.metadata["lidar_data_format"]["column_window"] = [0, int(mode.split("x")[0]) - 1]
        for key in ("udp_profile_lidar", "udp_profile_imu"):
            if key in params:
                self.metadata["lidar_data_format"][key] = params[key]
        self.metadata["sensor_info"]["initialization_id"] = int(self.metadata["sensor_info"]["initialization_id"]) + 1
        self._initializing_left = self.initializing_polls
        return HTTPStatus.NO_CONTENT, None

    def _fault(self) -> str | None:
        with self._lock:
            if self.hang_all:
                return "hang"
            if self.fail_first > 0:
                self.fail_first -= 1
                return "fail"
            if self.hang_first > 0:
                self.hang_first -= 1
                return "hang"
        return None

    def _handler(self):
        emulator = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args):  # quiet: the tests read `requests`
                pass

            def _serve(self, method: str) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                body = self.rfile.read(length) if length else b""
                fault = emulator._fault()
                if fault == "hang":
                    emulator.requests.append(Request(method, self.path, body, None))
                    emulator._release.wait(emulator.hang_s)
                    self.close_connection = True
                    return
                if fault == "fail":
                    status, answer = HTTPStatus.SERVICE_UNAVAILABLE, {"error": "emulated failure"}
                else:
                    status, answer = emulator._answer(method, self.path, body)
                emulator.requests.append(Request(method, self.path, body, int(status)))
                data = b"" if answer is None else json.dumps(answer).encode()
                self.send_response(status)
                if answer is not None:
                    self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self):
                self._serve("GET")

            def do_POST(self):
                self._serve("POST")

            def do_PUT(self):
                self._serve("PUT")

        return Handler


def main() -> None:
    p = argparse.ArgumentParser(description="An Ouster sensor's HTTP API on 127.0.0.1, from a metadata file.")
    p.add_argument("--metadata", required=True, help="firmware 3.x metadata JSON (e.g. common/config/ouster_os1_128.json)")
    p.add_argument("--port", type=int, default=18080)
    p.add_argument("--fail-first", type=int, default=0, help="answer this many requests with 503")
    p.add_argument("--hang-first", type=int, default=0, help="leave this many requests unanswered")
    a = p.parse_args()
    emulator = OusterEmulator(a.metadata, a.port)
    emulator.fail_first, emulator.hang_first = a.fail_first, a.hang_first
    print(f"Ouster HTTP API emulator on {emulator.url} (Ctrl-C ends it)", flush=True)
    try:
        emulator._server.serve_forever()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()

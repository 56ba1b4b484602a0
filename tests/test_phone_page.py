"""The phone page, in headless Chromium, against hisc-capture logging a replayed simulated capture: it shows the live
status, the odometry's state, the map's cells and the start jump seen on the LiDAR and the wearer's suit, refuses a
tap without the pairing token, starts with it (the log grows), and stops."""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from capture_harness import CaptureDaemon, ReplayProcess, make_sim_capture, wait_until, TOKEN

from hisc4d.paths import REPO_ROOT

WEB = REPO_ROOT / "device" / "web"
CHROMIUM, CHROMEDRIVER = shutil.which("chromium"), shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(not (CHROMIUM and CHROMEDRIVER),
                                reason="Debian's chromium and chromium-driver are installed by scripts/setup")


@pytest.fixture(scope="module")
def sim():
    return make_sim_capture()


@pytest.fixture
def daemon(tmp_path, sim):
    d = CaptureDaemon(tmp_path, metadata=sim.metadata, record=False)
    rig = json.loads(d.rig.read_text())
    rig["capture"]["http"]["static_dir"] = str(WEB)
    d.rig.write_text(json.dumps(rig, indent=2))
    d.start()
    # The simulated capture's own log carries every stream: lidar, IMU and both suits.
    sender = ReplayProcess(d, "--log", str(sim.log), "--speed", "1", "--loop")
    yield d
    sender.stop()
    d.stop()


@pytest.fixture
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--force-device-scale-factor=1", "--window-size=360,760"):
        options.add_argument(arg)
    options.binary_location = CHROMIUM
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    phone_screen(driver, 360, 740)
    yield driver
    driver.quit()


def phone_screen(driver, width: int, height: int) -> None:
    """The page's viewport as a phone's (the window's own size includes the browser's frame)."""
    driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                           {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})


def page_text(driver, element_id: str) -> str:
    return driver.execute_script(f"return document.getElementById('{element_id}').textContent").strip()


def alive_streams(driver) -> set[str]:
    # Read in one script: the rows are replaced on every update.
    texts = driver.execute_script(
        "return Array.from(document.querySelectorAll('#stream-rows td.alive')).map((c) => c.textContent)")
    return {t.lstrip("● ").strip() for t in texts}


def start_jump_seen(driver) -> set[str]:
    """The rows of the sync table whose start cell says seen."""
    rows = driver.execute_script(
        "return Array.from(document.querySelectorAll('#sync-rows tr')).map((r) => "
        "[r.cells[0].textContent, r.cells[1].className])")
    return {name for name, cls in rows if cls == "seen"}


def capture_has_start_jump(sim) -> bool:
    gt = np.load(sim.dir / "gt.npz")
    return "start_jump_apex_s" in gt.files and float(gt["start_jump_apex_s"]) > 0


def screenshot(driver, name: str, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    driver.execute_script("window.scrollTo(0, 0)")
    driver.save_screenshot(str(folder / name))


def http_up(daemon) -> bool:
    try:
        return daemon.http("GET", "/api/status")[0] == 200
    except OSError:
        return False


def test_phone_page_reads_status_and_controls_recording_with_the_token(daemon, browser, sim, tmp_path):
    wait_until(lambda: http_up(daemon), 20, "the daemon's HTTP API")
    browser.get(f"http://127.0.0.1:{daemon.http_port}/")
    wait_until(lambda: page_text(browser, "state") == "READY", 20, "the page to show the idle daemon")
    wanted = {"Ouster lidar", "Ouster imu", "suit: wearer", "suit: second"}
    try:
        wait_until(lambda: wanted <= alive_streams(browser), 30, f"the page to show {wanted} alive")
    except BaseException:
        print("daemon:", [(s["name"], s["alive"], s["count"]) for s in daemon.status()["streams"]], alive_streams(browser))
        raise
    wait_until(lambda: page_text(browser, "odom").split(",")[0] in ("tracking", "degraded"), 60,
               "the page to show the odometry tracking")
    wait_until(lambda: browser.execute_script("return view.cells.size") > 0, 30, "a map cell on the page")
    if capture_has_start_jump(sim):
        wait_until(lambda: {"LiDAR", "wearer"} <= start_jump_seen(browser), 60,
                   "the page to show the start jump seen on the LiDAR and the wearer's suit")
    shots = Path(os.environ.get("HISC_PHONE_SCREENSHOTS", tmp_path / "screens"))
    screenshot(browser, "phone_portrait_idle.png", shots)

    # Without the token the tap is refused and nothing changes.
    browser.find_element("id", "toggle").click()
    wait_until(lambda: "refused" in page_text(browser, "notice"), 10, "the page to say the tap was refused")
    assert daemon.status()["recording"] is False

    browser.find_element("id", "token").send_keys(TOKEN)
    browser.find_element("css selector", "#token-form button").click()
    wait_until(lambda: "token saved" in page_text(browser, "token-state"), 10, "the page to keep the token")
    wait_until(lambda: browser.find_element("id", "toggle").is_enabled(), 10, "the button to be ready")
    browser.find_element("id", "toggle").click()
    wait_until(lambda: "RECORDING" in page_text(browser, "state"), 10, "the page to show recording")
    assert daemon.status()["recording"] is True
    first = daemon.status()["log_bytes"]
    wait_until(lambda: daemon.status()["log_bytes"] > first + 100_000, 10, "the log to grow")
    wait_until(lambda: page_text(browser, "elapsed") not in ("--:--", "0:00"), 10, "the elapsed time to run")
    assert page_text(browser, "toggle") == "STOP"
    screenshot(browser, "phone_portrait_recording.png", shots)
    phone_screen(browser, 740, 360)
    time.sleep(0.5)
    screenshot(browser, "phone_landscape_recording.png", shots)

    browser.find_element("id", "toggle").click()
    wait_until(lambda: page_text(browser, "state") == "READY", 10, "the page to show the stop")
    status = daemon.status()
    assert status["recording"] is False
    [session] = daemon.sessions()
    assert sum(f.stat().st_size for f in session.glob("*.lcm")) > first


def test_static_files_stay_inside_their_folder(daemon):
    import urllib.request

    wait_until(lambda: http_up(daemon), 20, "the daemon's HTTP API")
    for path in ("/../../common/config/rig.json", "/%2e%2e/%2e%2e/common/config/rig.json", "/..%2f..%2frig.json"):
        req = urllib.request.Request(f"http://127.0.0.1:{daemon.http_port}{path}")
        try:
            with urllib.request.urlopen(req, timeout=5) as r:
                body = r.read()
                assert TOKEN.encode() not in body and b"pairing_token" not in body, path
        except urllib.error.HTTPError as e:
            assert e.code in (400, 403, 404), path
    with urllib.request.urlopen(f"http://127.0.0.1:{daemon.http_port}/app.js", timeout=5) as r:
        assert r.read() == (WEB / "app.js").read_bytes()


def test_requests_are_bounded_in_size(daemon):
    """A request body over the rig file's max_request_bytes is refused before any handler runs: a start with the
    right token but a 100 kB body does not start recording; a long URL is refused too."""
    import urllib.request

    wait_until(lambda: http_up(daemon), 20, "the daemon's HTTP API")
    limit = json.loads(daemon.rig.read_text())["capture"]["http"].get("max_request_bytes", 65536)
    req = urllib.request.Request(f"http://127.0.0.1:{daemon.http_port}/api/start", method="POST",
                                 data=b"x" * (limit + 35_000), headers={"X-Hisc-Token": TOKEN})
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(req, timeout=5)
    assert refused.value.code == 413
    assert not daemon.status()["recording"]
    with pytest.raises(urllib.error.HTTPError) as long_url:
        urllib.request.urlopen(f"http://127.0.0.1:{daemon.http_port}/api/status?{'a' * 20_000}", timeout=5)
    assert long_url.value.code in (400, 414)
    assert daemon.http("GET", "/api/status")[0] == 200  # and the server still answers

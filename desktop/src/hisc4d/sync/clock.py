"""A suit's clock against the LiDAR's, lidar_time = a + b * mocap_time, from matched jump apexes or from the host
receive times of two suits (the second person's from the wearer's, whose clock the jumps fix)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hisc4d.sync.jumps import Apex


@dataclass(frozen=True)
class ClockModel:
    offset_s: float  # a
    rate: float      # b
    method: str = ""

    def to_lidar(self, mocap_time_s):
        return self.offset_s + np.asarray(mocap_time_s, np.float64) * self.rate

    def to_mocap(self, lidar_time_s):
        return (np.asarray(lidar_time_s, np.float64) - self.offset_s) / self.rate

    @property
    def ppm(self) -> float:
        """The suit clock's rate error in parts per million (positive: the suit's clock runs fast)."""
        return (1.0 / self.rate - 1.0) * 1e6


def sync_error_s(estimate: ClockModel, truth: ClockModel, mocap_times_s: np.ndarray) -> float:
    """Sync error: the largest |estimated - true| LiDAR time of a mocap sample over the given mocap times (the
    clock error is linear in time, so it peaks at the first or the last frame)."""
    m = np.asarray(mocap_times_s, np.float64)
    m = np.array([m.min(), m.max()])
    return float(np.max(np.abs(estimate.to_lidar(m) - truth.to_lidar(m))))


def _pairs_under(model: ClockModel, lidar: list[Apex], mocap: list[Apex], tolerance_s: float):
    pairs, used = [], set()
    for m in mocap:
        t = model.to_lidar(m.time_s)
        k = int(np.argmin([abs(a.time_s - t) for a in lidar]))
        if abs(lidar[k].time_s - t) <= tolerance_s and k not in used:
            pairs.append((lidar[k], m))
            used.add(k)
    return pairs


def match_apexes(lidar: list[Apex], mocap: list[Apex], tolerance_s: float = 0.3) -> list[tuple[Apex, Apex]]:
    """Pairs the jumps of the two streams. Every pairing of one LiDAR jump with one mocap jump is a hypothesis of
    the offset; each maps all mocap jumps onto the LiDAR clock, where they must find a LiDAR jump within
    tolerance_s, and the clock fitted to the pairs found maps them again. The hypothesis with the most pairs wins,
    then the one with the smallest residual, so a jump seen by one stream only cannot shift a train of jumps."""
    if not lidar or not mocap:
        return []
    best, best_key = [], None
    for la in lidar:
        for ma in mocap:
            model = ClockModel(la.time_s - ma.time_s, 1.0)
            pairs = _pairs_under(model, lidar, mocap, tolerance_s)
            if len(pairs) >= 2:
                pairs = _pairs_under(fit_clock(pairs), lidar, mocap, tolerance_s) or pairs
            fit = fit_clock(pairs)
            resid = float(np.sqrt(np.mean([(a.time_s - fit.to_lidar(b.time_s)) ** 2 for a, b in pairs])))
            key = (-len(pairs), resid)
            if best_key is None or key < best_key:
                best, best_key = pairs, key
    return best


def fit_clock(pairs: list[tuple[Apex, Apex]]) -> ClockModel:
    """Least squares of lidar_apex = a + b * mocap_apex over the matched jumps (two: the start and end jumps give a
    and b exactly; one: the rate is taken as 1)."""
    if not pairs:
        raise ValueError("no matched jumps")
    tl = np.array([p[0].time_s for p in pairs])
    tm = np.array([p[1].time_s for p in pairs])
    if len(pairs) == 1 or np.ptp(tm) < 1.0:
        return ClockModel(float(np.mean(tl - tm)), 1.0, "one jump (rate 1)")
    ref = tm.mean()  # centred, so that a and b are not correlated through large clock values
    b, c = np.polyfit(tm - ref, tl, 1)
    return ClockModel(float(c - b * ref), float(b), f"{len(pairs)} jumps")


def receive_line(mocap_time_s: np.ndarray, receive_s: np.ndarray) -> tuple[float, float]:
    """receive = alpha + beta * mocap_time through the frames' host receive times: the slope by least squares, the
    intercept at the median residual (receive delays are skewed towards late, the median is robust to bursts)."""
    m = np.asarray(mocap_time_s, np.float64)
    r = np.asarray(receive_s, np.float64)
    ref = m.mean()
    beta, _ = np.polyfit(m - ref, r, 1)
    for _ in range(2):  # refit without the frames delayed by more than 5 ms over the line (bursts, queueing)
        res = r - beta * (m - ref)
        keep = res - np.median(res) < 0.005
        beta, _ = np.polyfit(m[keep] - ref, r[keep], 1)
    alpha = float(np.median(r - beta * (m - ref))) - beta * ref
    return alpha, float(beta)


def clock_via_receive_times(wearer: ClockModel, wearer_mocap_s, wearer_receive_s, other_mocap_s,
                            other_receive_s) -> ClockModel:
    """The other suit's clock through the host: both suits' frames reach the host over the same path with the same
    delay, so other mocap time -> host time -> wearer mocap time -> LiDAR time by the wearer's jump clock."""
    aw, bw = receive_line(wearer_mocap_s, wearer_receive_s)
    ao, bo = receive_line(other_mocap_s, other_receive_s)
    # host = ao + bo m_o ; m_w = (host - aw) / bw ; lidar = a + b m_w
    b = wearer.rate * bo / bw
    a = wearer.offset_s + wearer.rate * (ao - aw) / bw
    return ClockModel(float(a), float(b), "host receive times, through the wearer's clock")

"""Opening a capture: the device's LCM log folder (or a simulated one), or a folder without the device (Ouster pcap +
metadata + one Axis Studio BVH per performer). Scans stream; mocap, IMU, odometry and sync events are in memory."""

from hisc4d.capture.folder import Capture, open_capture  # noqa: F401
from hisc4d.capture.performer import PerformerMotion  # noqa: F401
from hisc4d.capture.scans import Scan  # noqa: F401
from hisc4d.capture.trajectory import Trajectory, read_tum, write_tum  # noqa: F401

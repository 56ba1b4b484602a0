"""Calibration (paper Sec. 4.2): the ground and marker planes of the first scans give R_WL; R_WI; the origin at the
wearer's feet."""

"""Synchronisation of the suits' clocks to the LiDAR's (paper Sec. 4.2): sync jumps, the clock model, resampling."""

"""The second person (paper Sec. 3.1): found in every LiDAR frame, tracked with the IMU's motion, its points cropped,
and placed by ICP of its visible vertices to them (Baseline 2)."""

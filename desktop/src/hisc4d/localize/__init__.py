"""First-person localisation (paper Sec. 3.2): the wearer's mocap in W and placed by the head-mounted LiDAR."""

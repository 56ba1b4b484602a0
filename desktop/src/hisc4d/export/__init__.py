"""The refiner's results in the formats others read: a SLOPER4D-style pickle, AMASS-style npz per person, the
scene mesh, the second person's cropped points and TUM trajectories."""

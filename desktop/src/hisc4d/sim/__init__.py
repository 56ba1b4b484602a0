"""Simulated capture rig: scenes, motion and sensors that emit the bytes of the real ones."""

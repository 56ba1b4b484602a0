"""Ouster OS-series decoding: metadata, packet profiles, frame assembly, XYZ; the rules are in docs/ouster.md."""

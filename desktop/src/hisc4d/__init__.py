"""HiSC4D desktop refiner."""

__version__ = "0.1.0"

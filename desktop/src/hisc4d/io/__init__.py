"""Readers and writers of the project's inputs and outputs."""

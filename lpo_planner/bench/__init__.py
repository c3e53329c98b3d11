"""Micro-benchmarks of the hot paths; each returns ``(name, median seconds per call)`` rows."""

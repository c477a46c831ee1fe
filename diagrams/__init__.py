"""Diagram builders (station, simulation) and report writers."""

"""Importers: recorded data of other robots and controllers -> the measured-run format."""

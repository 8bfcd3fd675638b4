"""Test-wide settings: files only, no display."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

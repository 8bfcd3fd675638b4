"""Measured data in, the cause out: replay, residuals, the effect catalog, selection."""

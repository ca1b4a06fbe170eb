"""Validation metrics and reference values for wavetank runs."""

"""Observers: wave gauges, pressure probes, conservation and the divergence guard."""

"""Exporters of plan results: animated meshcat HTML and matplotlib figures."""

"""Metrics and figures from bags."""

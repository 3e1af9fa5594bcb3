"""Offline simulation of the whole loop (plant, PI, reference, estimator) at the control period."""

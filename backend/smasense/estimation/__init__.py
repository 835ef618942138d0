"""Estimation: the beam model and (later) the self-sensing polynomial estimators."""

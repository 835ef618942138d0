"""Estimation: the self-sensing estimators. Their families (poly.py, play.py, learned.py), the one evaluator and
its per-tick cores, the live estimator, thresholds and validation, and the registry that fits and stores them."""

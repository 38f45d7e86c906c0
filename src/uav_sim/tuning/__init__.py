"""Tuning the reference controller's gains with AASCA and peer optimisers, scored by the in-process engine."""

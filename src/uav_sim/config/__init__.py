"""Scenarios: the model, the YAML reader, overrides, vehicle presets, variants, generators and the pre-flight check."""

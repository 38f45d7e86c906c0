"""In-process engines: every UAV in one loop, with the same step functions the nodes call."""

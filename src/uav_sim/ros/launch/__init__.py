"""Starting a mission graph: the orchestrator, the worker processes and multi-host parts."""

"""Parameter studies (`uav-formation sweep`) and the executor that runs many in-process rollouts on
workers for them, for `tune` and for benchmarks/robustness.py. No ROS: it flies the in-process engine."""

"""Scoring and analysis: metrics, tables, the report, latency, the view's step assembly and notebook frames.

Notebooks use `from uav_sim.analysis import load_bag`; nothing here needs a ROS install.
"""

from uav_sim.analysis.frames import (
                                    BagFrames,
                                    accel_frame,
                                    leader_frame,
                                    load_bag,
                                    mode_of,
                                    run_timing,
                                    uav_frame,
                                    variant_of,
)

__all__ = ["BagFrames", "accel_frame", "leader_frame", "load_bag", "mode_of", "run_timing", "uav_frame", "variant_of"]

"""Kill one UAV of a lockstep mission and respawn it, through the launcher's API.

    python examples/kill_and_respawn.py [--config config/paper.yaml] [--uav uav_4] [--at 6.0]
        [--after 1.0] [--set duration=8.0] [--runs runs] [--without]

The respawned node (a warm standby made with the mission) resumes from its UAV's last state,
takes its estimates from its neighbours, and rejoins --after seconds of mission time after
the kill. --without also flies the same kill without a respawn, in parallel, on its own
ROS_DOMAIN_ID: the study's baseline.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from uav_sim.app import MissionOptions, RunRecord, run_parallel, start

PAPER = Path(__file__).resolve().parents[1] / "config" / "paper.yaml"


def describe(name: str, r: RunRecord) -> None:
    """The record's metrics, and how the respawned UAV came back."""
    m = r.metrics
    print(f"{name}: J_total {m['J_total']:.4g}, final task error {m['final_task_error_m']:.4g} m over "
          f"{r.scored_uavs} UAVs, dropped {r.dropped}, recorded {r.recorded_pct:.1f} %, healthy {r.healthy} "
          f"(domain {r.domain})")
    for node, back in (r.respawned or {}).items():
        print(f"  respawned {node}: state from step {back['state_from_step']}, rejoined at step "
              f"{back['rejoin_step']}, final task error {back['final_task_error_m']:.4g} m")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(PAPER), help="scenario YAML (default: the paper's)")
    ap.add_argument("--uav", default="uav_4", help="the UAV node to kill (default uav_4)")
    ap.add_argument("--at", type=float, default=6.0, help="mission time of the kill, s (default 6)")
    ap.add_argument("--after", type=float, default=1.0, help="mission time from the kill to the rejoin, s")
    ap.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE", help="override a scenario key")
    ap.add_argument("--runs", default="runs", help="folder for the bags (default runs)")
    ap.add_argument("--without", action="store_true", help="also fly the kill without a respawn, in parallel")
    args = ap.parse_args(argv)

    def options(respawn: bool) -> MissionOptions:
        bag = Path(args.runs) / f"kill-{args.uav}" / ("respawn" if respawn else "no-respawn")
        return MissionOptions(args.config, "ref_pd", mode="lockstep", overrides=args.set, bag=bag, overwrite=True,
                              faults=[f"kill:{args.uav}@{args.at}"], respawn=respawn, respawn_after_s=args.after)

    print(f"kill {args.uav} at {args.at:g} s, respawn {args.after:g} s later (lockstep)")
    if args.without:
        with_respawn, without = run_parallel([options(True), options(False)])
        describe("with respawn", with_respawn)
        describe("without respawn", without)
        return 0 if with_respawn.healthy else 1
    mission = start(options(True))  # flies in the background; wait() hands back its RunRecord
    record = mission.wait(timeout=600)
    describe("with respawn", record)
    return 0 if record.healthy else 1


if __name__ == "__main__":
    raise SystemExit(main())

"""`run` and `compare`: parsed flags -> MissionOptions -> uav_sim.app, then the records printed."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from uav_sim.app.checks import MissionPlan
from uav_sim.cli.output import note, print_record, warn_unhealthy
from uav_sim.config.options import MissionOptions, Mode
from uav_sim.config.scenario import ConfigError


def mission_options(args: argparse.Namespace, variant: str, bag: str | None) -> MissionOptions:
    """The flags of `run` / `compare` as the launcher's options (part flags only on `run`)."""
    return MissionOptions(
        config=args.config, variant=variant, mode=args.mode, overrides=tuple(args.set), tuned=args.tuned, bag=bag,
        overwrite=args.overwrite, nodes_per_process=args.nodes_per_process, domain=args.domain,
        discovery=args.discovery, discovery_server=getattr(args, "discovery_server", None),
        start_discovery_server=getattr(args, "start_discovery_server", False), executor=args.executor,
        intra_process=args.intra_process == "on", transport=args.transport, bag_split_s=args.bag_split,
        faults=tuple(args.fault or ()), respawn=args.respawn, respawn_after_s=args.respawn_after,
        delay_ms=args.delay, loss_pct=args.loss, rt_priority=args.rt_priority, node_timeout_s=args.node_timeout,
        only=tuple(getattr(args, "only", None) or ()), roles=tuple(getattr(args, "role", None) or ()),
        force=getattr(args, "force", False), namespace=getattr(args, "namespace", None))


def print_notes(o: MissionOptions) -> None:
    """What the loss and the delay options do on this machine (once a command, after every check)."""
    if o.loss_pct is not None:
        note(f"--loss {o.loss_pct} drops {o.loss_pct} % of the UDP packets between UAV and leader processes "
             "(one network namespace each, nftables); UDP transport and subnet discovery forced")
    if o.delay_ms:
        note(f"--delay {o.delay_ms:g} ms is emulated in the nodes' receive path (no kernel delay queue on this "
             "machine)")


def cmd_run(args: argparse.Namespace) -> int:
    from uav_sim.app.api import run
    from uav_sim.app.checks import check

    plan = check(mission_options(args, args.variant, args.bag))  # everything checked before the old bag goes
    if plan.options.mode.graph:
        print_notes(plan.options)
    record = run(plan).to_dict()
    print_record(record, args.json)
    return warn_unhealthy([record])


def cmd_compare(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from uav_sim.app.api import run
    from uav_sim.config.variants import VARIANTS

    plans = checked_variants(args)
    records = []
    for variant in tqdm(VARIANTS, desc="variants", unit="run", file=sys.stderr, disable=args.quiet):
        records.append(run(plans.get(variant) or mission_options(args, variant, None)).to_dict())
    if args.json:
        from uav_sim.app.record import json_value

        print(json.dumps([{k: json_value(v) for k, v in r.items()} for r in records]))
        return warn_unhealthy(records)
    print_comparison(args, records)
    return warn_unhealthy(records)


def checked_variants(args: argparse.Namespace) -> dict[str, MissionPlan]:
    """A graph comparison: every variant's options and bag checked before any run or removal."""
    from uav_sim.app.bags import check_bag
    from uav_sim.app.checks import check, refuse_graph_options_inproc
    from uav_sim.config.variants import VARIANTS, load_variant

    refuse_graph_options_inproc(mission_options(args, "ref_pd", None))
    name = load_variant(args.config, "ref_pd", args.set, args.tuned)[0].name
    plans: dict[str, MissionPlan] = {}
    if args.mode == Mode.INPROC:
        return plans
    for variant in VARIANTS:
        bag = str(Path(args.runs) / name / f"{variant}-{args.mode}")
        if not Path(bag).resolve().is_relative_to(Path(args.runs).resolve()):
            raise ConfigError("--runs", "", f"{bag} would be outside {args.runs}")
        plans[variant] = check(mission_options(args, variant, bag))
        if len(plans) == 1:
            print_notes(plans[variant].options)
        check_bag(bag, args.overwrite)
    return plans


def print_comparison(args: argparse.Namespace, records: list[dict]) -> None:
    """The Table-2 comparison of every variant, and where the bags are."""
    from uav_sim.analysis.tables import comparison_markdown

    print(f"Scenario {records[0]['scenario']} ({args.config}), mode {args.mode}, "
          f"{records[0]['n_uavs']} UAVs, {records[0]['steps']} steps\n")
    print(comparison_markdown([(r["variant"], r) for r in records]))
    tuned = next((r["tuned"] for r in records if r["variant"] == "proposed"), None)
    print("\nproposed: " + (f"tuned parameters from {tuned}" if tuned else
                            "no tuned-parameter file, so it equals ref_pd"))
    print("Paper columns: Huang et al. 2024, Table 2 (MATLAB, loosely defined; compare trends).")
    if args.mode != Mode.INPROC:
        print("\nBags (score one again with `uav-formation score BAG`):")
        for r in records:
            print(f"  {r['variant']:<16} {r['bag']}   (stepping {r['wall_s']:.2f} s, start-up {r['startup_s']:.2f} s)")

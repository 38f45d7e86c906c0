"""The commands that need no mission graph: check, score, tune, sweep, report, bag recover and info, scenario new."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from uav_sim.app.bags import check_output_dir, check_output_file
from uav_sim.cli.output import EXIT_UNHEALTHY, print_record, warn_unhealthy
from uav_sim.config.scenario import ConfigError


def cmd_check(args: argparse.Namespace) -> int:
    """check: what a user needs before flying (uav_sim.app.preflight); exit 1 if it cannot fly well."""
    from uav_sim.app.preflight import format_preflight, preflight
    from uav_sim.config.variants import load_variant

    scenario, _ = load_variant(args.config, args.variant, args.set, args.tuned)
    f = preflight(scenario)
    if args.json:
        print(json.dumps({"scenario": scenario.name, "variant": args.variant, "law": scenario.law,
                          "spectral_radius": f.spectral_radius, "margin": 1.0 - f.spectral_radius,
                          "plain_spectral_radius": f.plain_spectral_radius, "rate_self_weight": f.rate_self_weight,
                          "rate_self_weight_auto": f.weight_auto, "authority_up": f.authority_up.tolist(),
                          "authority_down": f.authority_down.tolist(), "usable_fraction": f.usable_fraction,
                          "peak_demand": f.peak_demand.tolist(), "demand_ratio": f.demand_ratio.tolist(),
                          "demand_over_s": f.demand_over_s, "governor": f.governor,
                          "corrected_steps": f.corrected_steps, "slowed_steps": f.slowed_steps,
                          "failed_steps": f.failed_steps, "max_lag_m": f.max_lag_m, "max_lag_rad": f.max_lag_rad,
                          "final_lag_m": f.final_lag_m}))
    else:
        print("\n".join(format_preflight(scenario, args.variant, f)))
    problems = (["the consensus diverges"] if not f.stable else []) + \
        ([f"the governor failed on {f.failed_steps} steps"] if f.failed_steps else [])
    for problem in problems:
        print(f"uav-formation: warning: {args.config}: {problem}", file=sys.stderr)
    return EXIT_UNHEALTHY if problems else 0


def cmd_score(args: argparse.Namespace) -> int:
    """score: the metrics and health of a recorded bag, offline."""
    from uav_sim.analysis.bag_score import score_record
    from uav_sim.analysis.frames import variant_of
    from uav_sim.analysis.metrics import METRIC_KEYS
    from uav_sim.core.health import record_fields
    from uav_sim.records.bagio import BagError, read_bag

    try:
        r = read_bag(args.bag)
        metrics = score_record(r)
    except BagError as exc:
        raise ConfigError(str(args.bag), "", str(exc).removeprefix(f"{args.bag}: ")) from None
    record = {"bag": str(args.bag), "variant": variant_of(Path(args.bag)), "scenario": r.scenario.name,
              "n_uavs": r.scenario.n, "steps": r.scenario.steps, **{k: metrics[k] for k in METRIC_KEYS},
              **record_fields(metrics["health"]), "bag_rejected": r.rejected}
    if r.gaps:  # a fault's bag: scored over the UAVs that flew every step, as the run was
        record["scored_uavs"], record["gaps"] = metrics["scored_uavs"], metrics["gaps"]
    print_record(record, args.json)
    return warn_unhealthy([record])


def cmd_report(args: argparse.Namespace) -> int:
    """report: figures and report.md from the bags of one scenario."""
    from uav_sim.analysis.frames import load_bag
    from uav_sim.analysis.report import write_report
    from uav_sim.records.bagio import BagError

    frames = []
    for bag in args.bags:
        try:
            frames.append(load_bag(bag))
        except BagError as exc:
            raise ConfigError(str(bag), "", str(exc).removeprefix(f"{bag}: ")) from None
    names = {f.scenario.name for f in frames}
    if len(names) > 1:
        listed = ", ".join(sorted(names))
        raise ConfigError("report", "", f"bags of different scenarios ({listed}); report one scenario at a time")
    check_output_dir(args.out)
    files = write_report(frames, Path(args.out))
    print(f"wrote {len(files)} files to {args.out}: report.md and {len(files) - 1} figures")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    """tune: in-process rollouts of an optimiser; the tuned-parameter file it writes."""
    import shlex

    from uav_sim.config.scenario import load_scenario
    from uav_sim.tuning import search

    for cfg in args.config:
        load_scenario(cfg)  # bad scenarios stop here, with their one-line error
    if args.workers < 1:
        raise ConfigError("--workers", "", f"must be >= 1, got {args.workers}")
    if args.seed is not None and args.seed < 0:
        raise ConfigError("--seed", "", f"must be >= 0, got {args.seed}")
    check_output_file(args.out)  # before the rollouts, not after
    doc = search.tune(args.config, args.optimizer, args.budget, args.seed, args.pop_size, args.workers, args.quiet)
    command = "uav-formation " + " ".join(shlex.quote(a) for a in args.argv)
    path = search.write_tuned(doc, args.out, command)
    t = doc["tuning"]
    print(f"objective {t['objective']:.4g} (ref_pd {t['ref_pd_objective']:.4g}) after {t['rollouts']} rollouts "
          f"in {t['wall_s']} s; wrote {path}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """sweep: a parameter study (uav_sim.study); exit 1 when a run raised or its worker was lost."""
    import shlex

    from uav_sim.study.sweep import sweep

    if args.workers < 1:
        raise ConfigError("--workers", "", f"must be >= 1, got {args.workers}")
    check_output_dir(args.out)
    command = "uav-formation " + " ".join(shlex.quote(a) for a in args.argv)
    res = sweep(args.spec, args.out, args.workers, args.scheduler, args.quiet, command)
    c = {k: res.counts.get(k, 0) for k in ("ok", "unhealthy", "error", "lost")}
    figures = sum(p.suffix == ".png" for p in res.files)
    print(f"{res.runs} runs ({res.executed} run now on {res.where}, {res.reused} from the cache): "
          + ", ".join(f"{n} {k}" for k, n in c.items())
          + f"; wrote runs.parquet, runs.csv, study.md and {figures} figure(s) to {args.out}")
    failed = c["error"] + c["lost"]
    if failed:
        print(f"uav-formation: warning: {failed} run(s) failed; see {Path(args.out) / 'study.md'}", file=sys.stderr)
    return EXIT_UNHEALTHY if failed else 0


def cmd_bag(args: argparse.Namespace) -> int:
    """bag recover: a bag cut short by a crash made readable."""
    from uav_sim.records.splitbag import recover

    try:
        rep = recover(Path(args.bag))
    except ValueError as exc:
        raise ConfigError(str(args.bag), "", str(exc).removeprefix(f"{args.bag}: ")) from None
    cut = (f"; rewrote {', '.join(rep.cut_files)} from its complete chunks ({rep.kept_from_cut} messages kept, "
           "the original kept as .mcap.cut)") if rep.cut_files else "; no file was cut short"
    print(f"{args.bag}: {rep.messages} messages in {rep.files} files, metadata.yaml rewritten{cut}")
    return 0


def cmd_bag_info(args: argparse.Namespace) -> int:
    """bag info: a bag's metadata as `ros2 bag info` prints it (-t: topic names only; --json)."""
    import dataclasses
    import json

    from uav_sim.records.bag_info import format_info, format_topic_names, read_info

    try:
        info = read_info(Path(args.bag))
    except (ValueError, OSError) as exc:
        raise ConfigError(str(args.bag), "", str(exc).removeprefix(f"{args.bag}: ")) from None
    if args.json:
        print(json.dumps(dataclasses.asdict(info), indent=2))
    else:
        print(format_topic_names(info) if args.topic_name else format_info(info), end="")
    return 0


def cmd_scenario(args: argparse.Namespace) -> int:
    """scenario new: generate, check by loading it back, then write (never overwrite silently)."""
    import yaml

    from uav_sim.config.generate import new_scenario
    from uav_sim.config.scenario import load_scenario

    out = Path(args.out)
    check_output_file(args.out)
    if out.exists() and not args.overwrite:
        raise ConfigError("--out", "", f"{out} exists already (give --overwrite to replace it)")
    if args.name is not None and not args.name.strip():
        raise ConfigError("--name", "", "is empty; leave it out for the default <shape><n>-<graph>")
    try:
        doc = new_scenario(args.n, args.shape, args.spacing, args.graph, args.seed, args.vehicle, args.name)
    except ValueError as exc:
        raise ConfigError("scenario new", "", str(exc)) from None
    command = " ".join(["uav-formation scenario new", f"--n {args.n}", f"--shape {args.shape}",
                        f"--spacing {args.spacing:g}", f"--graph {args.graph}", f"--seed {args.seed}"])
    text = f"# Generated by `{command}`.\n" + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)
    tmp = out.with_name(out.name + ".tmp")
    tmp.parent.mkdir(parents=True, exist_ok=True)
    tmp.write_text(text)
    try:
        s = load_scenario(tmp)  # what we write must load like any scenario
    except ConfigError:
        tmp.unlink()
        raise
    tmp.replace(out)
    rho = s.stability.spectral_radius
    switched = f", consensus.rate_self_weight auto = {s.rate_self_weight:g} (the plain law: " \
        f"{s.stability.plain_spectral_radius:.4f})" if s.rate_self_weight else ""
    print(f"{out}: {s.n} UAVs ({args.shape}, {len(doc['graph']['edges'])} links, leader at UAV "
          f"{doc['graph']['leader'][0]}), {s.duration:g} s; discrete consensus spectral radius {rho:.4f}{switched}")
    if rho >= 1.0:
        print(f"uav-formation: warning: the discrete consensus diverges on this graph at kappa {s.kappa:g} "
              f"(spectral radius {rho:.4f} >= 1); more links (--graph random) or fewer UAVs may fix it",
              file=sys.stderr)
    return 0

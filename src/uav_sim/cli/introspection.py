"""The commands that talk to a live graph: topic list/echo/hz/bw/info, node list/info, graph, bag play."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from uav_sim.config.scenario import ConfigError


def _target(args: argparse.Namespace) -> Any:
    from uav_sim.ros.introspect.live import resolve_target

    return resolve_target(args.domain, args.run, args.discovery, args.discovery_server)


def cmd_topic(args: argparse.Namespace) -> int:
    from uav_sim.ros.introspect import live as ins

    if args.topic_command == "pub":
        return _topic_pub(args)
    target = _target(args)
    out = sys.stdout
    with ins.inspector(target) as insp:
        if args.topic_command == "list":
            for name, types in ins.topics(insp, args.include_hidden):
                print(f"{name} [{', '.join(types)}]" if args.show_types else name)
        elif args.topic_command == "info":
            print("\n".join(ins.topic_info(insp, args.topic, args.verbose, args.wait)).rstrip())
        elif args.topic_command == "echo":
            count = 1 if args.once else args.count
            n = ins.echo(insp, args.topic, args.field, count, args.timeout, out.write, args.wait)
            out.flush()
            if count is not None and n < count:
                print(f"uav-formation: {args.topic}: {n} of {count} messages before the timeout", file=sys.stderr)
                return 1
        elif args.topic_command == "bw":
            if args.window < 2:
                raise ConfigError("--window", "", f"must be >= 2, got {args.window}")
            if ins.bw(insp, args.topic, args.window, args.duration, lambda t: (out.write(t), out.flush()),
                      args.wait) is None:
                print(f"uav-formation: {args.topic}: fewer than 2 messages received", file=sys.stderr)
                return 1
        else:  # hz
            if args.window < 2:
                raise ConfigError("--window", "", f"must be >= 2, got {args.window}")
            st = ins.hz(insp, args.topic, args.window, args.duration, lambda t: (out.write(t), out.flush()),
                        args.wait)
            if st is None:
                print(f"uav-formation: {args.topic}: fewer than 3 messages received", file=sys.stderr)
                return 1
    return 0


def _topic_pub(args: argparse.Namespace) -> int:
    """topic pub: the message is built and checked before any node is made."""
    import math

    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from uav_sim.ros.introspect import live as ins
    from uav_sim.ros.introspect.publish import build_message, parse_values, publish
    from uav_sim.ros.transport.message_types import message_class

    if not (math.isfinite(args.rate) and args.rate > 0):
        raise ConfigError("--rate", "", f"must be a number > 0, got {args.rate}")
    if args.times is not None and args.times < 1:
        raise ConfigError("--times", "", f"must be >= 1, got {args.times}")
    if not 1 <= args.qos_depth <= 10_000:
        raise ConfigError("--qos-depth", "", f"must be 1..10000, got {args.qos_depth}")
    try:
        cls = message_class(args.message_type)
    except (ImportError, AttributeError, ValueError):
        raise ConfigError(args.message_type, "", "not a message type installed here (e.g. std_msgs/msg/String)") \
            from None
    msg = build_message(cls, parse_values(args.values))
    times = 1 if args.once else args.times
    wait_for = args.wait_matching_subscriptions
    wait_for = (1 if times is not None else 0) if wait_for is None else max(0, wait_for)
    qos = QoSProfile(depth=args.qos_depth, reliability=ReliabilityPolicy[args.qos_reliability.upper()],
                     durability=DurabilityPolicy[args.qos_durability.upper()])
    with ins.inspector(_target(args)) as insp:
        try:
            publish(insp.node, args.topic, msg, qos, args.rate, times, wait_for,
                    lambda t: (sys.stdout.write(t), sys.stdout.flush()), insp.spin)
        except KeyboardInterrupt:
            return 130
    return 0


def cmd_node(args: argparse.Namespace) -> int:
    from uav_sim.ros.introspect import live as ins

    with ins.inspector(_target(args)) as insp:
        if args.node_command == "info":
            print("\n".join(ins.node_info(insp, args.node, args.include_hidden, args.wait)))
            return 0
        for name in ins.nodes(insp, args.include_hidden):
            print(name)
    return 0


def cmd_graph(args: argparse.Namespace) -> int:
    from uav_sim.config.options import Mode
    from uav_sim.config.scenario import load_scenario
    from uav_sim.core.plan import mission_plan
    from uav_sim.ros.introspect import live as ins

    target = _target(args)
    mode = args.graph_mode
    if args.config:
        scenario = load_scenario(args.config)
    elif target.run_dir is not None:
        scenario = load_scenario(target.run_dir / "scenario.yaml")
        info = json.loads((target.run_dir / "run.json").read_text())
        mode = mode or info.get("mode")
    else:
        raise ConfigError("graph", "", f"no run directory of domain {target.domain} found; pass --config or --run")
    mode = mode or Mode.LOCKSTEP.value
    with ins.inspector(target, {p.name for p in mission_plan(scenario, mode)}) as insp:
        diff = ins.compare_links(ins.expected_links(scenario, mode), ins.live_links(insp))
    if args.json:
        print(json.dumps({"domain": target.domain, "ok": diff.ok, "absent": diff.absent, "extra": diff.extra,
                          "links": {u: {"heard": h, "missing": m, "unexpected": x} for u, h, m, x in diff.rows}},
                         indent=2))
    else:
        print("\n".join(ins.format_graph(diff, target.domain)))
    return 0 if diff.ok else 1


def cmd_bag_play(args: argparse.Namespace) -> int:
    """bag play: the bag's messages back on their topics, with their recorded QoS and pace."""
    import math

    from uav_sim.ros.playback import play

    if not (math.isfinite(args.rate) and args.rate > 0):
        raise ConfigError("--rate", "", f"must be a number > 0, got {args.rate}")
    if not (math.isfinite(args.delay) and args.delay >= 0):
        raise ConfigError("--delay", "", f"must be a number >= 0, got {args.delay}")
    if args.domain is not None and not 0 <= args.domain <= 232:
        raise ConfigError("--domain", "", f"must be 0..232, got {args.domain}")
    if args.wait_for_subscribers < 0:
        raise ConfigError("--wait-for-subscribers", "", f"must be >= 0, got {args.wait_for_subscribers}")
    try:
        n = play(args.bag, rate=args.rate, loop=args.loop, delay_s=args.delay, topics=args.topics, domain=args.domain,
                 wait_for=args.wait_for_subscribers,
                 skipped=lambda t, ty: print(f"{args.bag}: not playing {t} ({ty} is not installed here)",
                                             file=sys.stderr))
    except ValueError as exc:
        raise ConfigError(str(args.bag), "", str(exc).removeprefix(f"{args.bag}: ")) from None
    except KeyboardInterrupt:
        return 130
    print(f"{args.bag}: published {n} messages", file=sys.stderr)
    return 0

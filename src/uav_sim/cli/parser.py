"""`uav-formation` command line: run one variant, compare all variants.

Bad input (configs, overrides, paths) ends with one line on stderr and exit code 2.

Exit codes:
  0    ok
  1    an unhealthy run (uav_sim.core.health: the formation error or the spread of the frame
       estimates passed its bound, a value went non-finite, the governor failed): `run`,
       `compare` and `score` print their output, then one warning line a run on stderr;
       or a failed mission (a node crashed, the graph stalled); `graph`: a link differs
       from the scenario; `topic echo/hz`: too few messages; `sweep`: a run raised or its
       worker was lost
  2    bad input (configs, overrides, paths, options)
  130  interrupted (Ctrl-C; the bag is closed and readable)
"""

from __future__ import annotations

import argparse

from uav_sim.cli import introspection, missions, offline
from uav_sim.cli.output import EXIT_BAD_INPUT
from uav_sim.config.options import Discovery, Executor, Mode, Transport
from uav_sim.config.variants import VARIANTS

EXIT_CODES = __doc__[__doc__.index("Exit codes:"):].rstrip()
MODES = tuple(m.value for m in Mode)
DISCOVERY = tuple(d.value for d in Discovery)
EPILOG = {"epilog": EXIT_CODES, "formatter_class": argparse.RawDescriptionHelpFormatter}


class OneLineParser(argparse.ArgumentParser):
    """argparse's errors in one line (its default prints the whole usage first), exit code 2;
    the subcommands' parsers are made of this class too."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The whole command line: every command, its flags and its help."""
    parser = OneLineParser(prog="uav-formation", description=__doc__.splitlines()[0], epilog=EXIT_CODES,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    _mission_commands(sub)
    _offline_commands(sub)
    _topic_and_node_commands(sub)
    _file_commands(sub)
    graph = sub.add_parser("graph", help="the live consensus graph against the scenario's edges")
    inspect_options(graph)
    graph.add_argument("--config", help="scenario to compare with (default: the run directory's)")
    graph.add_argument("--mode", dest="graph_mode", choices=MODES[1:], help="mission mode (default: the run's)")
    graph.add_argument("--json", action="store_true", help="the comparison as JSON instead of text")
    graph.set_defaults(func=introspection.cmd_graph)
    return parser


def common_options(p: argparse.ArgumentParser) -> None:
    """The scenario and the output of run and compare."""
    p.add_argument("--config", required=True, help="scenario YAML file")
    p.add_argument("--mode", choices=MODES, default=Mode.INPROC.value,
                   help="inproc: the in-process engine; lockstep / realtime: the ROS 2 node graph")
    p.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="override a scenario key (YAML value), e.g. consensus.kappa=8")
    p.add_argument("--tuned", help="tuned-parameter file for --variant proposed")
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    unstable_option(p)


def _mission_commands(sub: argparse._SubParsersAction) -> None:
    run = sub.add_parser("run", help="run one variant and print its metrics", **EPILOG)
    common_options(run)
    graph_options(run)
    part_options(run)
    run.add_argument("--variant", choices=VARIANTS, default="ref_pd")
    run.add_argument("--bag", help="bag directory to record (lockstep, realtime); must not exist")
    run.set_defaults(func=missions.cmd_run)

    cmp_ = sub.add_parser("compare", help="run every variant and print the Table-2 comparison", **EPILOG)
    common_options(cmp_)
    graph_options(cmp_)
    cmp_.add_argument("--runs", default="runs", help="folder for the bags of lockstep/realtime runs (default runs)")
    cmp_.add_argument("--quiet", action="store_true", help="no progress bar")
    cmp_.set_defaults(func=missions.cmd_compare)


def _offline_commands(sub: argparse._SubParsersAction) -> None:
    check = sub.add_parser("check", help="before flying: consensus stability, authority, the manoeuvre's demand, "
                                         "what the reference controller will slow", **EPILOG)
    check.add_argument("config", help="scenario YAML file")
    check.add_argument("--variant", choices=VARIANTS, default="ref_pd", help="variant to check (default ref_pd)")
    check.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE",
                       help="override a scenario key (YAML value)")
    check.add_argument("--tuned", help="tuned-parameter file for --variant proposed")
    check.add_argument("--json", action="store_true", help="one JSON object on stdout")
    unstable_option(check)
    check.set_defaults(func=offline.cmd_check)

    score = sub.add_parser("score", help="metrics and health of a recorded bag (no ROS needed)", **EPILOG)
    score.add_argument("bag", help="bag directory written by a lockstep or realtime run")
    score.add_argument("--json", action="store_true", help="one JSON object on stdout")
    score.set_defaults(func=offline.cmd_score)

    tune = sub.add_parser("tune", help="tune the cooperation parameters by in-process rollouts")
    tune.add_argument("--config", action="append", required=True, help="scenario YAML (repeat for several)")
    tune.add_argument("--optimizer", default="aasca-robust",
                      choices=("aasca", "aasca-robust", "de", "cmaes", "random"))
    tune.add_argument("--budget", type=int, default=600, help="rollouts (objective evaluations)")
    tune.add_argument("--seed", type=int, default=1)
    tune.add_argument("--pop-size", type=int, default=20)
    tune.add_argument("--workers", type=int, default=2, help="processes for the rollouts")
    tune.add_argument("--out", required=True, help="tuned-parameter YAML to write")
    tune.add_argument("--quiet", action="store_true", help="no progress bar")
    tune.set_defaults(func=offline.cmd_tune)

    sweep = sub.add_parser("sweep", help="a parameter study: a grid or sample of scenario keys, variants and "
                                         "seeds, in-process; a table, figures and study.md (docs/sweep.md)", **EPILOG)
    sweep.add_argument("spec", help="study spec YAML (base / generate / draw, variants, seeds, set, grid / sample)")
    sweep.add_argument("--out", required=True, help="folder for runs.parquet, runs.csv, runs.jsonl (the cache "
                                                     "a second call resumes from), figures/ and study.md")
    sweep.add_argument("--workers", type=int, default=2, help="local processes for the runs (default 2)")
    sweep.add_argument("--scheduler", metavar="tcp://HOST:8786",
                       help="run on the workers of this Dask scheduler instead (--workers is then theirs)")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(func=offline.cmd_sweep)

    report = sub.add_parser("report", help="paper-style figures and a markdown report from bags")
    report.add_argument("bags", nargs="+", help="bag directories (runs of one scenario)")
    report.add_argument("--out", required=True, help="folder for report.md and the PNG figures")
    report.set_defaults(func=offline.cmd_report)


def _topic_and_node_commands(sub: argparse._SubParsersAction) -> None:
    topic = sub.add_parser("topic", help="inspect the topics of a running mission (like ros2 topic)")
    tsub = topic.add_subparsers(dest="topic_command", required=True)
    t_list = tsub.add_parser("list", help="topic names")
    t_list.add_argument("-t", "--show-types", action="store_true", help="with their message types")
    t_list.add_argument("--include-hidden", action="store_true", help="also topics with a '_' name part")
    t_echo = tsub.add_parser("echo", help="print messages as YAML")
    t_echo.add_argument("topic")
    t_echo.add_argument("--once", action="store_true", help="one message, then exit")
    t_echo.add_argument("--count", type=int, help="this many messages, then exit")
    t_echo.add_argument("--field", help="print only this field, e.g. pose.pose.position or position.0")
    t_echo.add_argument("--timeout", type=float, help="give up after this many seconds")
    t_hz = tsub.add_parser("hz", help="receive rate and period statistics")
    t_hz.add_argument("topic")
    t_hz.add_argument("--window", type=int, default=10000, help="messages in the statistics window")
    t_hz.add_argument("--duration", type=float, help="stop after this many seconds (default: Ctrl-C)")
    t_bw = tsub.add_parser("bw", help="bandwidth: bytes a second and message sizes")
    t_bw.add_argument("topic")
    t_bw.add_argument("-w", "--window", type=int, default=100, help="messages in the statistics window (default 100)")
    t_bw.add_argument("--duration", type=float, help="stop after this many seconds (default: Ctrl-C)")
    t_pub = tsub.add_parser("pub", help="publish a message built from YAML values")
    t_pub.add_argument("topic")
    t_pub.add_argument("message_type", help="e.g. std_msgs/msg/String")
    t_pub.add_argument("values", nargs="?", default="", help="YAML mapping of field values, e.g. \"{data: hi}\"")
    t_pub.add_argument("-r", "--rate", type=float, default=1.0, help="publishing rate in Hz (default 1)")
    once = t_pub.add_mutually_exclusive_group()
    once.add_argument("-1", "--once", action="store_true", help="publish one message and exit")
    once.add_argument("-t", "--times", type=int, help="publish this many messages and exit")
    t_pub.add_argument("-w", "--wait-matching-subscriptions", type=int, metavar="N",
                       help="wait for N matching subscriptions first (default 1 with --once or --times, else 0)")
    t_pub.add_argument("--qos-reliability", choices=("reliable", "best_effort"), default="reliable")
    t_pub.add_argument("--qos-durability", choices=("volatile", "transient_local"), default="volatile")
    t_pub.add_argument("--qos-depth", type=int, default=10)
    t_info = tsub.add_parser("info", help="type, publisher and subscription counts, QoS")
    t_info.add_argument("topic")
    t_info.add_argument("-v", "--verbose", action="store_true", help="every endpoint with its QoS")
    for p in (t_list, t_echo, t_hz, t_bw, t_pub, t_info):
        inspect_options(p)
        p.add_argument("--wait", type=float, default=6.0, help="seconds to wait for the topic to appear")
        p.set_defaults(func=introspection.cmd_topic)

    node = sub.add_parser("node", help="inspect the nodes of a running mission (like ros2 node)")
    nsub = node.add_subparsers(dest="node_command", required=True)
    n_list = nsub.add_parser("list", help="node names")
    n_list.add_argument("--include-hidden", action="store_true")
    n_info = nsub.add_parser("info", help="a node's publishers, subscribers, services and actions")
    n_info.add_argument("node", help="node name, e.g. /uav_1")
    n_info.add_argument("--include-hidden", action="store_true", help="also hidden topics and services")
    n_info.add_argument("--wait", type=float, default=6.0, help="seconds to wait for the node to appear")
    for p in (n_list, n_info):
        inspect_options(p)
        p.set_defaults(func=introspection.cmd_node)


def _file_commands(sub: argparse._SubParsersAction) -> None:
    from uav_sim.config.generate import GRAPHS, SHAPES

    bag = sub.add_parser("bag", help="bag maintenance")
    bsub = bag.add_subparsers(dest="bag_command", required=True)
    b_rec = bsub.add_parser("recover", help="make a bag cut short by a crash readable (keeps every complete chunk)")
    b_rec.add_argument("bag", help="bag directory")
    b_rec.set_defaults(func=offline.cmd_bag)
    b_info = bsub.add_parser("info", help="files, duration, messages and topics of a bag (like ros2 bag info)")
    b_info.add_argument("bag", help="bag directory")
    b_info.add_argument("-t", "--topic-name", action="store_true", help="only the topic names")
    b_info.add_argument("--json", action="store_true", help="the same as JSON")
    b_info.set_defaults(func=offline.cmd_bag_info)
    b_play = bsub.add_parser("play", help="publish a recorded mission back onto its topics (like ros2 bag play)")
    b_play.add_argument("bag", help="bag directory")
    b_play.add_argument("--rate", type=float, default=1.0, help="times the recorded pace (default 1)")
    b_play.add_argument("--loop", action="store_true", help="play again from the start until Ctrl-C")
    b_play.add_argument("--delay", type=float, default=0.0, help="seconds to wait before the first message, "
                        "so that subscribers match (default 0)")
    b_play.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                        help="start once every played topic has N matched subscribers (default 0: do not wait)")
    b_play.add_argument("--topics", nargs="+", default=(), help="only these topics")
    b_play.add_argument("--domain", type=int, help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else 0)")
    b_play.set_defaults(func=introspection.cmd_bag_play)

    scen = sub.add_parser("scenario", help="scenario files")
    ssub = scen.add_subparsers(dest="scenario_command", required=True)
    s_new = ssub.add_parser("new", help="generate a scenario: N UAVs in a shape, a graph, the paper's manoeuvre")
    s_new.add_argument("--n", type=int, required=True, help="number of UAVs")
    s_new.add_argument("--shape", choices=SHAPES, default="line")
    s_new.add_argument("--spacing", type=float, default=0.8, help="distance between neighbours, m (default 0.8)")
    s_new.add_argument("--graph", choices=GRAPHS, default="tree", help="communication graph (default tree)")
    s_new.add_argument("--seed", type=int, default=0, help="seed of the random graph")
    s_new.add_argument("--vehicle", default="drones2024", help="vehicle preset (default drones2024)")
    s_new.add_argument("--name", help="scenario name (default <shape><n>-<graph>)")
    s_new.add_argument("--out", required=True, help="scenario file to write")
    s_new.add_argument("--overwrite", action="store_true", help="replace an existing file")
    s_new.set_defaults(func=offline.cmd_scenario)


def inspect_options(p: argparse.ArgumentParser) -> None:
    """Which running mission an inspection command looks at."""
    p.add_argument("--domain", type=int, help="ROS_DOMAIN_ID of the mission (default: --run, $ROS_DOMAIN_ID, "
                                               "or the newest live run under ./runs)")
    p.add_argument("--run", help="run directory of the mission (runs/<bag>.run); its run.json names the domain")
    p.add_argument("--discovery", choices=DISCOVERY, help="discovery range (default: the run's)")
    p.add_argument("--discovery-server", metavar="HOST:PORT", help="its discovery server (default: the run's)")


def unstable_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-unstable", action="store_true",
                   help="fly a consensus setting that diverges (for the ablation; same as "
                        "--set consensus.allow_unstable=true)")


def graph_options(p: argparse.ArgumentParser) -> None:
    """How a lockstep or realtime mission runs (MissionOptions' graph fields)."""
    p.add_argument("--nodes-per-process", default="auto", metavar="K|all|auto",
                   help="pack K UAV nodes into one process and executor; all: every node of the mission in "
                        "one process (its nodes hand their messages over directly: the fastest layout); "
                        "auto (default): all, or 1 with --fault, --loss, --only or --role, which need a process "
                        "per node")
    p.add_argument("--domain", type=int, help="ROS_DOMAIN_ID (default: a free one)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing bag of a previous run")
    p.add_argument("--force", action="store_true",
                   help="fly a mission the CPU estimate refuses (realtime: more CPU per step than the period "
                        "gives; lockstep: stepping estimated over 5x the mission time)")
    p.add_argument("--discovery", choices=DISCOVERY, default=Discovery.LOCALHOST.value,
                   help="DDS discovery range (default localhost, so parallel runs never cross-talk)")
    p.add_argument("--rt-priority", type=int, metavar="P",
                   help="run the node processes under SCHED_FIFO at priority P (1..99; root or CAP_SYS_NICE): "
                        "other processes no longer delay a realtime tick")
    p.add_argument("--namespace", metavar="NS",
                   help="run every node and topic under the ROS namespace NS (/fleet_a/uav_1/state, ...), so "
                        "missions can share a domain; the bag keeps the names without it")
    p.add_argument("--executor", choices=tuple(e.value for e in Executor), default=Executor.EVENTS.value,
                   help="rclpy executor of the worker processes (default events: the EventsExecutor "
                        "keeps realtime periods steady; single: rclpy's SingleThreadedExecutor)")
    p.add_argument("--intra-process", choices=("on", "off"), default="on",
                   help="on (default): with every node in one process, the nodes hand their messages to each "
                        "other directly, as rclcpp's intra-process communication does, and a topic goes through "
                        "DDS only while a reader in another process (topic echo) is matched; off: every message "
                        "goes through Fast DDS (other layouts always do)")
    p.add_argument("--fault", action="append", metavar="SPEC",
                   help="inject a fault: kill:uav_4@6.0 (SIGKILL at mission time 6 s) or pause:uav_1@6.0+1.0 "
                        "(SIGSTOP for 1 s of wall time); repeatable")
    p.add_argument("--delay", type=float, default=0.0, metavar="MS",
                   help="delay every message a UAV or the leader receives by MS milliseconds (emulated in the "
                        "nodes' receive path: this kernel has no delay queue)")
    p.add_argument("--respawn", action="store_true",
                   help="restart every UAV node a kill fault took down; it rejoins from its neighbours' "
                        "consensus and max-distance state --respawn-after seconds of mission time later")
    p.add_argument("--respawn-after", type=float, default=1.0, metavar="S",
                   help="mission time between a kill and the respawned node's first step (default 1)")
    p.add_argument("--loss", type=int, default=None, metavar="P",
                   help="drop P %% of the UDP packets between UAVs and the leader: every such node runs in its "
                        "own network namespace behind an nftables rule (root; forces UDP and subnet discovery)")
    p.add_argument("--node-timeout", type=float, default=2.0, metavar="S",
                   help="lockstep: the clock drops a node that sends nothing for a step for S seconds (default 2)")
    p.add_argument("--bag-split", type=float, default=2.0, metavar="S",
                   help="start a new bag file every S seconds of mission time (default 2; a crash loses at "
                        "most the open file's last chunk)")
    p.add_argument("--transport", choices=tuple(t.value for t in Transport), default=Transport.DEFAULT.value,
                   help="Fast DDS transports: default (shared memory on one host, UDP between hosts) "
                        "or udp only (every message crosses the network stack)")


def part_options(p: argparse.ArgumentParser) -> None:
    """Running a part of the graph here, the rest on other hosts of the same domain."""
    p.add_argument("--only", action="append", metavar="NODE[,NODE]",
                   help="run only these nodes here, e.g. uav_1,uav_2 (the others run elsewhere)")
    p.add_argument("--role", action="append", metavar="ROLE[,ROLE]",
                   help="run only the nodes of these roles here: uav, leader, clock, recorder")
    p.add_argument("--discovery-server", metavar="HOST:PORT",
                   help="discover through a Fast DDS discovery server instead of multicast")
    p.add_argument("--start-discovery-server", action="store_true",
                   help="also start the server (fast-discovery-server from the wheels) at that address")

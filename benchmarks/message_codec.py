"""Per-message cost of the nodes' CDR codec (uav_msgs_py.cdr) against rclpy's.

    python benchmarks/message_codec.py [--calls 5000] [--repeat 7] [--out FILE]

For each per-step message: our encode (a buffer laid out once, only the stamp and the
values written), our decode field by field, a topic's VectorReader (offsets learnt from
the first message), and rclpy filling a message object and serializing it / deserializing
it and reading its values (what the nodes did before). Medians over `--repeat` batches of
`--calls` calls, microseconds per message, all in one run.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from datetime import date

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from report_io import publish
from uav_msgs_py import cdr, convert
from uav_msgs_py.topics import XI_NAMES, ZETA_NAMES


def per_call_us(fn, calls: int, repeat: int) -> float:
    """Median over `repeat` batches of the time per call (us)."""
    fn()  # warm caches and lazy imports
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - t) / calls * 1e6)
    return statistics.median(times)


def cases():
    """(message, our encode, our decode, our reader, rclpy encode, rclpy decode); None: not done."""
    from nav_msgs.msg import Odometry

    rng = np.random.default_rng(0)
    xi = [rng.normal(size=6) for _ in range(3)]
    state = np.r_[rng.normal(size=6), rng.uniform(-1, 1, 3), rng.normal(size=3)]
    consensus = cdr.VectorWriter("uav_3", XI_NAMES, (6, 6, 6))
    maxdist = cdr.VectorWriter("uav_3", ZETA_NAMES, (6, 0, 0))
    odometry = cdr.OdometryWriter("uav_3")
    c_bytes = bytes(consensus.encode(10_000_000, *xi))
    m_bytes = bytes(maxdist.encode(10_000_000, xi[0]))
    o_bytes = bytes(odometry.encode(10_000_000, state))
    c_msg, m_msg, o_msg = convert.new_consensus("uav_3"), convert.new_maxdist("uav_3"), convert.new_odometry("uav_3")
    read_c, read_m = cdr.VectorReader(), cdr.VectorReader()
    yield ("JointState, consensus (18 doubles)", lambda: consensus.encode(10_000_000, *xi),
           lambda: cdr.decode_vector_values(c_bytes), lambda: read_c(c_bytes),
           lambda: serialize_message(convert.fill_vector(c_msg, 10_000_000, *xi)),
           lambda: convert.vector_arrays(deserialize_message(c_bytes, JointState)))
    yield ("JointState, max-distance (6 doubles)", lambda: maxdist.encode(10_000_000, xi[0]),
           lambda: cdr.decode_vector_values(m_bytes), lambda: read_m(m_bytes),
           lambda: serialize_message(convert.fill_vector(m_msg, 10_000_000, xi[0])),
           lambda: convert.vector_arrays(deserialize_message(m_bytes, JointState)))
    yield ("Odometry, state", lambda: odometry.encode(10_000_000, state), lambda: cdr.decode_odometry(o_bytes), None,
           lambda: serialize_message(convert.fill_odometry(o_msg, 10_000_000, state)),
           lambda: convert.odometry_to_state(deserialize_message(o_bytes, Odometry)))
    values = [(f"received /uav_{i}/consensus", str(1000 + i)) for i in range(24)]
    yield ("DiagnosticArray, 24 key-values (written only)",
           lambda: cdr.encode_diagnostics(10_000_000, "uav_3", 0, "ok", values), None, None,
           lambda: serialize_message(_diagnostics(values)), None)


def _diagnostics(values):
    """What the nodes built before cdr.encode_diagnostics: rclpy's message objects."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    status = DiagnosticStatus(name="uav_3", hardware_id="uav_3", level=DiagnosticStatus.OK, message="ok",
                              values=[KeyValue(key=k, value=v) for k, v in values])
    msg = DiagnosticArray(status=[status])
    convert.set_stamp(msg.header.stamp, 10_000_000)
    msg.header.frame_id = "uav_3"
    return msg


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    rows = ["| message | encode: ours / rclpy (us) | decode: ours field by field / VectorReader / rclpy (us) |",
            "|---|---|---|"]
    for name, *fns in cases():
        enc, dec, reader, ros_enc, ros_dec = (f"{per_call_us(f, args.calls, args.repeat):.2f}" if f else "-"
                                              for f in fns)
        rows.append(f"| {name} | {enc} / {ros_enc} | {dec} / {reader} / {ros_dec} |")
    text = "\n".join([f"# Message codec ({date.today().isoformat()})", "",
                      f"Command: `python benchmarks/message_codec.py --calls {args.calls} --repeat {args.repeat}`; "
                      f"{platform.machine()}, Python {platform.python_version()}; medians of {args.repeat} batches "
                      f"of {args.calls} calls, one run.", "", *rows])
    publish(text, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

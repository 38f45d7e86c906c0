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
    """(message, our encode, our decode, our reader or None, rclpy encode, rclpy decode)."""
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    rows = ["| message | encode: ours / rclpy (us) | decode: ours field by field / VectorReader / rclpy (us) |",
            "|---|---|---|"]
    for name, enc, dec, reader, ros_enc, ros_dec in cases():
        us = [per_call_us(f, args.calls, args.repeat) for f in (enc, ros_enc, dec)]
        read_us = f"{per_call_us(reader, args.calls, args.repeat):.2f}" if reader else "-"
        ros_dec_us = per_call_us(ros_dec, args.calls, args.repeat)
        rows.append(f"| {name} | {us[0]:.2f} / {us[1]:.2f} | {us[2]:.2f} / {read_us} / {ros_dec_us:.2f} |")
    text = "\n".join([f"# Message codec ({date.today().isoformat()})", "",
                      f"Command: `python benchmarks/message_codec.py --calls {args.calls} --repeat {args.repeat}`; "
                      f"{platform.machine()}, Python {platform.python_version()}; medians of {args.repeat} batches "
                      f"of {args.calls} calls, one run.", "", *rows])
    publish(text, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

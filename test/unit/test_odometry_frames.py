"""The Odometry convention: the pose in "world", the twist in the body frame, both ways."""

from __future__ import annotations

import numpy as np

from uav_consensus.frames import rotation
from uav_msgs_py import cdr
from uav_msgs_py.odometry_frames import ODOMETRY_VALUES, as_heard, decode_values, encode_values

RNG = np.random.default_rng(2026)


def _states(count: int) -> np.ndarray:
    """Random 12-states with |theta| < 90 deg (where the Z-Y-X angles invert), some extreme."""
    s = RNG.normal(0.0, 10.0, (count, 12))
    s[:, 6:8] = RNG.uniform(-1.5, 1.5, (count, 2))
    s[:, 8] = RNG.uniform(-3.1, 3.1, count)
    s[::7, 3:6] *= 1e-9  # near hover
    return s


def _euler_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """R = Rz(psi) Ry(theta) Rx(phi), written out independently of the kernels."""
    cx, sx, cy, sy, cz, sz = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def test_decode_inverts_encode():
    values, back = np.empty(ODOMETRY_VALUES), np.empty(12)
    for s in _states(1000):
        encode_values(s, values)
        decode_values(np.concatenate([s[:3], values[:4]]), values[4:], back)
        assert np.array_equal(back[:3], s[:3])
        scale = (1.0 + np.abs(s).max()) / np.cos(s[7])  # the Euler rates divide by cos(theta)
        np.testing.assert_allclose(back, s, rtol=0, atol=1e-13 * scale)


def test_the_twist_is_in_the_body_frame():
    """linear = R^T v; angular = the body rates, R^T dR/dt = [w]x (a numerical derivative of R)."""
    values = np.empty(ODOMETRY_VALUES)
    for s in _states(300):
        encode_values(s, values)
        R = _euler_matrix(*s[6:9])
        np.testing.assert_allclose(R, rotation(s[6:9]), atol=1e-12)  # the stack's own convention
        np.testing.assert_allclose(values[4:7], R.T @ s[3:6], atol=1e-12 * (1 + np.abs(s[3:6]).max()))
        h = 1e-6
        dR = (_euler_matrix(*(s[6:9] + h * s[9:12])) - _euler_matrix(*(s[6:9] - h * s[9:12]))) / (2 * h)
        skew = R.T @ dR
        w = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        np.testing.assert_allclose(values[7:10], w, atol=1e-6 * (1 + np.abs(s[9:12]).max()))


def test_a_yawed_uav_flying_north_moves_along_its_minus_y():
    s = np.zeros(12)
    s[3], s[8] = 1.0, np.pi / 2  # world +x, nose to +y
    values = np.empty(ODOMETRY_VALUES)
    encode_values(s, values)
    np.testing.assert_allclose(values[4:7], [0.0, -1.0, 0.0], atol=1e-15)


def test_the_engine_hears_what_a_node_decodes_bit_for_bit():
    """as_heard (the engine's neighbour rows) == the CDR writer and reader (a node's)."""
    s = _states(500)
    heard = np.empty_like(s)
    as_heard(s, heard)
    writer = cdr.OdometryWriter("uav_1")
    for i in range(len(s)):
        frame, sender, decoded = cdr.decode_odometry(writer.encode(i, s[i]))
        assert (frame, sender) == (b"world", b"uav_1")
        assert np.array_equal(decoded, heard[i])


def test_straight_up_decodes_to_a_non_finite_state():
    """theta = 90 deg: the Euler rates are not defined; validation rejects the state."""
    from uav_msgs_py.validation import check_state

    values = np.zeros(ODOMETRY_VALUES)
    values[:4] = [0.0, np.sqrt(0.5), 0.0, np.sqrt(0.5)]  # theta = 90 deg
    values[9] = 1.0  # a yaw rate
    out = np.empty(12)
    decode_values(np.concatenate([np.zeros(3), values[:4]]), values[4:], out)
    assert check_state(out) is not None


def test_warm_up_compiles_every_kernel_in_a_fresh_process():
    """What the nodes call while they start: afterwards no state encode or decode compiles (a
    first run after an install compiled them at step 0 in nine processes, past the clock's
    node timeout)."""
    import subprocess
    import sys

    code = ("from uav_msgs_py import cdr, odometry_frames as f\n"
            "import numpy as np\n"
            "f.warm_up()\n"
            "before = {k.__name__: len(k.signatures) for k in (f.as_heard, f.encode_values, f.decode_values)}\n"
            "data = cdr.OdometryWriter('uav_1').encode(0, np.ones(12))\n"
            "cdr.decode_odometry(data)\n"
            "after = {k.__name__: len(k.signatures) for k in (f.as_heard, f.encode_values, f.decode_values)}\n"
            "print(before == after and all(before.values()))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "True"

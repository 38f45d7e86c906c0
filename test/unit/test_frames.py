"""Reference-frame kinematics and the extreme-point acceleration model."""

from __future__ import annotations

import numpy as np
import pytest

from uav_consensus.frames import euler_rate_matrix, rotation
from uav_reference_ctrl.accel_model import affine_model, extreme_points, point_accelerations


def smooth_xi(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth test trajectory of the frame (position and all three angles move)."""
    w = np.array([0.7, 1.1, 0.5, 0.9, 1.3, 0.6])
    a = np.array([1.0, -0.5, 0.8, 0.6, 0.4, 1.2])
    ph = np.array([0.1, 0.4, 0.2, 0.3, 0.5, 0.7])
    xi = a * np.sin(w * t + ph)
    dxi = a * w * np.cos(w * t + ph)
    ddxi = -a * w**2 * np.sin(w * t + ph)
    return xi, dxi, ddxi


def skew_to_vec(s: np.ndarray) -> np.ndarray:
    return np.array([s[2, 1], s[0, 2], s[1, 0]])


def test_rotation_is_orthonormal_zyx():
    rng = np.random.default_rng(1)
    for _ in range(50):
        d = rng.uniform(-np.pi, np.pi, 3)
        r = rotation(d)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
        rx = np.array([[1, 0, 0], [0, np.cos(d[0]), -np.sin(d[0])], [0, np.sin(d[0]), np.cos(d[0])]])
        ry = np.array([[np.cos(d[1]), 0, np.sin(d[1])], [0, 1, 0], [-np.sin(d[1]), 0, np.cos(d[1])]])
        rz = np.array([[np.cos(d[2]), -np.sin(d[2]), 0], [np.sin(d[2]), np.cos(d[2]), 0], [0, 0, 1]])
        np.testing.assert_allclose(r, rz @ ry @ rx, atol=1e-12)


def test_w_times_rates_is_the_angular_velocity_of_r():
    h = 1e-6
    for t in np.linspace(0, 5, 11):
        xi, dxi, _ = smooth_xi(t)
        r_dot = (rotation(smooth_xi(t + h)[0][3:]) - rotation(smooth_xi(t - h)[0][3:])) / (2 * h)
        omega_fd = skew_to_vec(r_dot @ rotation(xi[3:]).T)
        np.testing.assert_allclose(euler_rate_matrix(xi[3:]) @ dxi[3:], omega_fd, atol=1e-7)


@pytest.mark.parametrize("rotate", [True, False])
def test_affine_model_matches_finite_difference_of_a_rigid_point(rotate):
    """rotate: d is given in the frame; otherwise d is the world offset at this instant."""
    d_body = np.array([[0.3, 2.0, -0.4], [-1.0, 0.5, 0.8]])
    h = 1e-4
    for t in np.linspace(0, 4, 9):
        xi, dxi, ddxi = smooth_xi(t)
        d_model = d_body if rotate else d_body @ rotation(xi[3:]).T  # rows R(t) b

        def point(tau: float, b: np.ndarray) -> np.ndarray:
            x = smooth_xi(tau)[0]
            return x[:3] + rotation(x[3:]) @ b

        acc, _ = point_accelerations(xi, dxi, ddxi, d_model, rotate)
        for k, b in enumerate(d_body):
            fd = (point(t + h, b) - 2 * point(t, b) + point(t - h, b)) / h**2
            np.testing.assert_allclose(acc[k], fd, atol=2e-5)


def test_paper_g1_matches_ours_except_its_sign_typo():
    """Paper eq. (71) G1 = -[d]x W except entry (2,1), whose d1 sin(beta) has the wrong sign."""
    rng = np.random.default_rng(2)
    for _ in range(20):
        d = rng.normal(size=3)
        xi = np.concatenate([np.zeros(3), rng.uniform(-1, 1, 3)])
        g, hv, v = np.empty((3, 6)), np.empty(3), np.empty((1, 3))
        affine_model(xi, np.zeros(6), d[None], False, g, hv, v)
        d1, d2, d3 = d
        sb, cb, sg, cg = np.sin(xi[4]), np.cos(xi[4]), np.sin(xi[5]), np.cos(xi[5])
        paper = np.array([
            [d3 * cb * sg + d2 * sb, cg * d3, -d2],
            [d1 * sb - d3 * cb * cg, d3 * sg, d1],
            [d2 * cb * cg - d1 * cb * sg, -d2 * sg - d1 * cg, 0.0],
        ])
        ours = g[:, 3:]
        mask = np.ones((3, 3), bool)
        mask[1, 0] = False
        np.testing.assert_allclose(ours[mask], paper[mask], atol=1e-12)
        assert ours[1, 0] == pytest.approx(-d1 * sb - d3 * cb * cg)
        np.testing.assert_allclose(g[:, :3], np.eye(3))


def test_extreme_point_modes():
    zeta = np.array([1.0, 2.0, 0.5, -1.0, -2.0, -0.5])
    box = extreme_points(zeta, "box8")
    assert box.shape == (8, 3)
    assert {tuple(p) for p in box} == {(x, y, z) for x in (1, -1) for y in (2, -2) for z in (0.5, -0.5)}
    np.testing.assert_array_equal(extreme_points(zeta, "corners2"), [[1, 2, 0.5], [-1, -2, -0.5]])
    shifted = np.array([3.0, 2.0, 1.0, 1.0, 1.0, 1.0])
    grown = extreme_points(shifted, "box8", include_origin=True)
    assert grown.min(axis=0).tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="unknown extreme_points mode 'hull'"):
        extreme_points(zeta, "hull")

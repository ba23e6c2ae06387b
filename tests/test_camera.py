"""The shared pinhole camera: one focal length and one set of ray slopes for every consumer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from haltnav_agent.camera import focal_px, principal_point, ray_slopes


def test_focal_length_and_principal_point() -> None:
    assert focal_px(320, 90.0) == pytest.approx(160.0)
    assert focal_px(640, 60.0) == pytest.approx(320.0 / math.tan(math.radians(30.0)))
    assert principal_point(320, 240) == (159.5, 119.5)


def test_ray_slopes_are_read_only_and_centred() -> None:
    cols, rows = ray_slopes(5, 3, 90.0)
    assert cols.tolist() == pytest.approx([-0.8, -0.4, 0.0, 0.4, 0.8])
    assert rows.tolist() == pytest.approx([-0.4, 0.0, 0.4])
    with pytest.raises(ValueError):
        cols[0] = 1.0


def test_simulator_scorers_and_policies_share_the_rays() -> None:
    from haltnav_agent.executor.policies.localmap import DepthCamera, obstacle_points
    from haltnav_agent.executor.sim.camera import Camera
    from haltnav_agent.rvh.geometry import CameraModel

    cam = Camera(64, 48, 70.0)
    model = CameraModel(64, 48, 70.0)
    assert (cam.focal, cam.cx, cam.cy) == (model.fx, model.cx, model.cy)
    sx, sy, rows, cols = model.rays(2, 3)
    assert np.array_equal(sx[0], cam.col_slope[cols].astype(np.float32))
    assert np.array_equal(sy[:, 0], cam.row_slope[rows].astype(np.float32))
    # A wall 2 m ahead filling the image comes back 2 m ahead from the local policy's points.
    depth = np.full((48, 64), 2.0, np.float32)
    forward, _ = obstacle_points(depth, DepthCamera(hfov_deg=70.0, height_m=0.88))
    assert forward.size and np.allclose(forward, 2.0)

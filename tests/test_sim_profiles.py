"""World profiles: the packaged parameter sets and the noise models they drive."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from haltnav_agent.errors import UserError
from haltnav_agent.executor.sim.profiles import (
    PROFILE_NAMES,
    ActuationNoise,
    DepthNoise,
    OdometryNoise,
    RgbNoise,
    get_profile,
    noisy_depth,
    noisy_rgb,
    odometry_increment,
    profile_from_table,
    sample_motion,
)


def test_every_packaged_profile_loads_and_only_ideal_is_ideal() -> None:
    profs = {n: get_profile(n) for n in PROFILE_NAMES}
    assert profs["ideal"].is_ideal
    assert not profs["realistic"].is_ideal and not profs["harsh"].is_ideal
    # realistic is the habitat challenge's actuation: LoCoBot Proportional at 0.5
    real = profs["realistic"]
    assert real.actuation.multiplier == 0.5 and real.actuation.forward_lateral == (0.042, 0.1517)
    assert real.description and "LoCoBot" in real.description
    harsh, real_odo = profs["harsh"], real.odometry
    assert harsh.odometry.alpha3 > real_odo.alpha3 and harsh.depth.max_range_m < 8.0


def test_unknown_profile_and_unknown_keys_are_named() -> None:
    with pytest.raises(UserError, match="unknown profile 'noisy'.*realistic"):
        get_profile("noisy")
    with pytest.raises(UserError, match=r"\[p.depth\].*rms_per_m"):
        profile_from_table("p", {"depth": {"rms_per_m": 0.1}})
    with pytest.raises(UserError, match="unknown section 'lidar'"):
        profile_from_table("p", {"lidar": {}})


def test_scaling_zero_removes_noise_and_two_doubles_it() -> None:
    real = get_profile("realistic")
    zero = get_profile("realistic", 0.0)
    rng = np.random.default_rng(0)
    assert sample_motion(zero.actuation, 0.25, 0.0, rng) == pytest.approx(
        sample_motion(ActuationNoise(), 0.25, 0.0, rng)
    )
    assert zero.world.walking_people == 0 and zero.depth.missing_p == 0.0
    assert zero.label == "realistic x0"
    two = real.scaled(2.0)
    assert two.actuation.multiplier == 2 * real.actuation.multiplier
    assert two.odometry.alpha1 == pytest.approx(4 * real.odometry.alpha1)  # a variance
    assert two.depth.edge_dropout_p == min(1.0, 2 * real.depth.edge_dropout_p)
    with pytest.raises(UserError, match=">= 0"):
        real.scaled(-1.0)


def test_noisy_forward_step_overshoots_on_average_and_never_goes_backwards() -> None:
    act = get_profile("realistic").actuation
    rng = np.random.default_rng(1)
    steps = [sample_motion(act, 0.25, 0.0, rng) for _ in range(4000)]
    along = np.array([s.along for s in steps])
    # mean 0.25 + 0.5 * 0.017, std 0.5 * 0.0837, truncated at 3 sigma and at -0.95 * 0.25
    assert abs(along.mean() - 0.2585) < 0.004
    assert abs(along.std() - 0.0418) < 0.004
    assert along.min() >= 0.25 * 0.05 - 1e-12
    assert np.abs(np.array([s.lateral for s in steps]) - 0.021).max() <= 3 * 0.0759 + 1e-9


def test_noisy_turns_are_mirror_images_and_keep_their_direction() -> None:
    act = get_profile("harsh").actuation
    turn = math.radians(15.0)
    left = [sample_motion(act, 0.0, turn, np.random.default_rng(s)) for s in range(300)]
    right = [sample_motion(act, 0.0, -turn, np.random.default_rng(s)) for s in range(300)]
    assert all(a.yaw == pytest.approx(-b.yaw) for a, b in zip(left, right, strict=True))
    assert min(a.yaw for a in left) >= 0.05 * turn - 1e-12


def test_odometry_is_exact_without_alphas_and_drifts_with_distance() -> None:
    rng = np.random.default_rng(2)
    assert odometry_increment(OdometryNoise(), 0.3, 0.1, 0.2, 0.5, rng) == pytest.approx(
        (0.3, 0.1, 0.2)
    )
    odo = get_profile("realistic").odometry
    short = [odometry_increment(odo, 0.25, 0.0, 0.0, 0.0, rng)[0] - 0.25 for _ in range(2000)]
    long = [odometry_increment(odo, 1.0, 0.0, 0.0, 0.0, rng)[0] - 1.0 for _ in range(2000)]
    assert np.std(long) == pytest.approx(4 * np.std(short), rel=0.15)
    # A turn in place is not mistaken for a quarter turn by its small slip.
    turn = [odometry_increment(odo, 0.0, 0.02, 0.26, 0.0, rng)[2] - 0.26 for _ in range(2000)]
    assert np.std(turn) < 0.02


def _wall(z: float) -> np.ndarray:
    return np.full((60, 80), z, np.float32)


def test_depth_error_grows_with_the_square_of_range() -> None:
    dn = DepthNoise(rms_per_m2=0.0038)
    rng = np.random.default_rng(3)
    e1 = noisy_depth(_wall(1.0), None, dn, 100.0, rng) - 1.0
    e3 = noisy_depth(_wall(3.0), None, dn, 100.0, rng) - 3.0
    assert e1.std() == pytest.approx(0.0038, rel=0.1)
    assert e3.std() == pytest.approx(9 * 0.0038, rel=0.1)


def test_depth_range_quantisation_left_band_and_dropouts() -> None:
    rng = np.random.default_rng(4)
    q = noisy_depth(_wall(2.0), None, DepthNoise(quant_per_m2=0.01), 100.0, rng)
    assert np.allclose(q / 0.04, np.round(q / 0.04))  # a 4 cm step at 2 m
    far = noisy_depth(_wall(9.0), None, DepthNoise(max_range_m=8.0), 100.0, rng)
    assert not far.any()
    band = noisy_depth(_wall(1.0), None, DepthNoise(baseline_m=0.05), 100.0, rng)
    assert not band[:, :5].any() and band[:, 5:].all()  # B * f / z = 5 px
    step = _wall(1.0)
    step[:, 40:] = 3.0
    edged = noisy_depth(step, None, DepthNoise(edge_dropout_p=1.0), 100.0, rng)
    assert not edged[:, 39:41].any() and edged[:, :39].all() and edged[:, 41:].all()
    rgb = np.full((60, 80, 3), 200, np.uint8)
    rgb[:30] = 10
    dark = noisy_depth(_wall(1.0), rgb, DepthNoise(dark_luma=35, dark_dropout_p=1.0), 100.0, rng)
    assert not dark[:30].any() and dark[30:].all()


def test_depth_noise_is_reproducible_from_its_seed() -> None:
    dn = replace(get_profile("realistic").depth)
    a = noisy_depth(_wall(2.0), None, dn, 200.0, np.random.default_rng(5))
    b = noisy_depth(_wall(2.0), None, dn, 200.0, np.random.default_rng(5))
    assert np.array_equal(a, b)


def test_rgb_noise_has_its_sigma_and_gain_scales_brightness() -> None:
    img = np.full((50, 50, 3), 120, np.uint8)
    rng = np.random.default_rng(6)
    out = noisy_rgb(img, RgbNoise(sigma=25.5), 1.0, rng).astype(float)
    assert out.std() == pytest.approx(25.5, rel=0.08)
    bright = noisy_rgb(img, RgbNoise(), 1.5, rng)
    assert (bright == 180).all()


def test_a_turns_sideways_slip_is_not_read_as_a_quarter_turn() -> None:
    # Regression: the rotate-translate-rotate split read an 8 cm slip as +-90 degrees turns,
    # each with its rotation noise, so one turn could throw the heading off by 10 degrees.
    odo = get_profile("realistic").odometry
    rng = np.random.default_rng(7)
    yaw_err = [odometry_increment(odo, 0.0, 0.08, 0.26, 0.0, rng)[2] - 0.26 for _ in range(2000)]
    assert np.std(yaw_err) < 0.015

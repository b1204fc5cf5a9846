"""Canvas geometry and its reachability."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from npst_robot.kinematics.canvas import Canvas
from npst_robot.kinematics.ik import ready_posture, solve_position_ik
from npst_robot.kinematics.model import ArmModel

MODEL = ArmModel.from_config()
CANVAS = Canvas.from_config()
cells = st.tuples(st.integers(0, 15), st.integers(0, 15))


def test_default_canvas_is_the_verified_placement():
    assert (CANVAS.rows, CANVAS.cols) == (16, 16)
    assert CANVAS.cell_size_m == pytest.approx(0.02)
    np.testing.assert_allclose(CANVAS.centre, [0.40, -0.35, 0.20])
    # The canvas faces the robot: normal along -x.
    np.testing.assert_allclose(CANVAS.normal, [-1.0, 0.0, 0.0])


def test_cell_layout_row_zero_on_top_column_zero_on_the_robots_left():
    top_left = CANVAS.cell_centre((0, 0))
    bottom_right = CANVAS.cell_centre((15, 15))
    np.testing.assert_allclose(top_left, [0.40, -0.35 + 0.15, 0.20 + 0.15])
    np.testing.assert_allclose(bottom_right, [0.40, -0.35 - 0.15, 0.20 - 0.15])
    assert CANVAS.cell_centre((1, 0))[2] == pytest.approx(top_left[2] - 0.02)  # rows go down
    assert CANVAS.cell_centre((0, 1))[1] == pytest.approx(top_left[1] - 0.02)  # columns go to -y
    # The grid env's start (8, 0) is toward the midline, its target (8, 15) outward.
    assert CANVAS.cell_centre((8, 0))[1] > CANVAS.cell_centre((8, 15))[1]


def test_cell_index_round_trip():
    for i in range(CANVAS.n_cells):
        assert CANVAS.cell_index(CANVAS.cell_from_index(i)) == i
    assert CANVAS.cell_index((8, 15)) == 8 * 16 + 15
    with pytest.raises(ValueError):
        CANVAS.cell_centre((16, 0))
    with pytest.raises(ValueError):
        CANVAS.cell_from_index(256)


@settings(max_examples=100, deadline=None)
@given(cells, st.floats(-0.0099, 0.0099), st.floats(-0.0099, 0.0099), st.floats(-0.009, 0.009))
def test_points_near_a_centre_map_back_to_that_cell(cell, du, dv, dn):
    p = CANVAS.cell_centre(cell) + du * CANVAS.col_axis + dv * CANVAS.row_axis + dn * CANVAS.normal
    hit = CANVAS.nearest_cell(p)
    assert hit.cell == cell
    assert hit.on_canvas
    assert hit.in_plane_outside_m == 0.0
    assert hit.off_plane_m == pytest.approx(dn, abs=1e-12)
    assert hit.distance_m == pytest.approx(math.sqrt(du * du + dv * dv + dn * dn), abs=1e-12)


def test_off_canvas_points_clamp_and_report_the_distance():
    left_of_top_left = CANVAS.cell_centre((0, 0)) - 0.05 * CANVAS.col_axis  # 4 cm past the border
    hit = CANVAS.nearest_cell(left_of_top_left)
    assert hit.cell == (0, 0)
    assert hit.in_plane_outside_m == pytest.approx(0.04)
    assert hit.distance_m == pytest.approx(0.05)
    assert not hit.on_canvas
    far_off_plane = CANVAS.cell_centre((5, 5)) + 0.1 * CANVAS.normal
    hit = CANVAS.nearest_cell(far_off_plane)
    assert hit.cell == (5, 5) and not hit.on_canvas
    assert hit.off_plane_m == pytest.approx(0.1)


def test_overrides_and_validation(tmp_path):
    c = Canvas.from_config(cell_size_m=0.015)
    assert c.cell_size_m == 0.015 and c.centre_m == CANVAS.centre_m
    with pytest.raises(ValueError):
        Canvas(row_direction=(0, 0, -1), col_direction=(0, 0, 1))
    with pytest.raises(ValueError):
        Canvas(cell_size_m=0.0)


def test_bounds_cover_every_centre():
    lo, hi = CANVAS.bounds_m()
    for cell in CANVAS.raster():
        p = CANVAS.cell_centre(cell)
        assert np.all(p >= lo - 1e-12) and np.all(p <= hi + 1e-12)


def _walk(seed):
    q = seed
    worst = np.inf
    for cell in CANVAS.raster():
        res = solve_position_ik(MODEL, CANVAS.cell_centre(cell), q)
        assert res.success, (cell, res)
        q = res.q
        assert CANVAS.nearest_cell(MODEL.tcp_position(q)).cell == cell
        worst = min(worst, float(np.min(np.minimum(q - MODEL.lower_rad, MODEL.upper_rad - q))))
    return worst


def test_all_256_cells_reachable_from_the_ready_posture_with_margin():
    ready = ready_posture(MODEL, CANVAS.centre, np.array(CANVAS.ready_seed_rad))
    assert ready.success
    worst = _walk(ready.q)
    # Well clear of the IK's own 5 deg clamp, not merely on it.
    assert worst >= math.radians(10.0), math.degrees(worst)


def test_all_256_cells_reachable_from_the_raw_seed_inside_the_margin():
    worst = _walk(np.array(CANVAS.ready_seed_rad))
    assert worst >= MODEL.config.limit_margin_rad - 1e-9


def test_a_canvas_out_of_reach_fails_the_walk():
    far = Canvas(centre_m=(0.9, -0.35, 0.20))
    res = solve_position_ik(MODEL, far.cell_centre((8, 8)), np.array(far.ready_seed_rad))
    assert not res.success

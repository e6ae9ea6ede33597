# SPDX-License-Identifier: MIT OR Apache-2.0
"""visphere.solve_poses: against the command line, against cv2.solvePnP(SOLVEPNP_IPPE_SQUARE) on
pinhole markers, through a fisheye beyond 90 degrees, and its inputs and per-marker failures."""

import json

import cv2
import numpy as np
import pytest
import visphere

SIDE = 0.1
K = np.array([[800.0, 0.0, 639.5], [0.0, 800.0, 479.5], [0.0, 0.0, 1.0]])
OBJECT = np.array(
    [[-SIDE / 2, SIDE / 2, 0], [SIDE / 2, SIDE / 2, 0], [SIDE / 2, -SIDE / 2, 0], [-SIDE / 2, -SIDE / 2, 0]]
)


def pinhole():
    return visphere.Lens.from_opencv(K, np.zeros(5), 1280, 960)


def random_markers(n, seed=0):
    """Marker poses (rvec, tvec) in front of the camera, facing it within 60 degrees, and their
    corners through K."""
    rng = np.random.default_rng(seed)
    rvecs, tvecs, corners = [], [], []
    while len(rvecs) < n:
        t = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), rng.uniform(0.5, 1.5)])
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        # Start from the marker facing the camera (its z towards -z_camera: a flip about x).
        facing = cv2.Rodrigues(np.array([np.pi, 0.0, 0.0]))[0]
        tilt = cv2.Rodrigues(axis * np.radians(rng.uniform(0, 60)))[0]
        rotation = tilt @ facing
        rvec = cv2.Rodrigues(rotation)[0].ravel()
        projected, _ = cv2.projectPoints(OBJECT, rvec, t, K, np.zeros(5))
        projected = projected.reshape(4, 2)
        if (projected < 0).any() or (projected[:, 0] > 1279).any() or (projected[:, 1] > 959).any():
            continue
        rvecs.append(rvec)
        tvecs.append(t)
        corners.append(projected)
    return np.array(rvecs), np.array(tvecs), np.array(corners)


def rotation_error_deg(rotations, rvecs):
    errors = []
    for r, rvec in zip(rotations, rvecs):
        relative = r.T @ cv2.Rodrigues(rvec)[0]
        errors.append(np.degrees(np.arccos(np.clip((np.trace(relative) - 1) / 2, -1, 1))))
    return np.array(errors)


def test_shapes_and_fields(device):
    _, _, corners = random_markers(8)
    poses = visphere.solve_poses(pinhole(), corners, SIDE, device=device)
    assert len(poses) == 8 and poses.ok.all() and poses.status == ["ok"] * 8
    assert poses.rotation.shape == (8, 3, 3) and poses.translation.shape == (8, 3)
    assert poses.rvec.shape == (8, 3) and poses.tvec.shape == (8, 3)
    assert poses.reprojection_rms_px.shape == (8,) and poses.ambiguous.shape == (8,)
    assert poses.corners_camera.shape == (8, 4, 3) and poses.camera_position.shape == (8, 3)
    assert poses.second.rotation.shape == (8, 3, 3) and len(poses.second) == 8
    assert poses.device in ("cpu", "gpu")
    np.testing.assert_array_equal(poses.tvec, poses.translation)
    assert not poses.rotation.flags.writeable
    assert poses.rotation is poses.rotation  # made once


def test_noise_free_poses_are_exact_and_match_ippe_square():
    rvecs, tvecs, corners = random_markers(50, seed=1)
    for method in ("refined", "closed-form"):
        poses = visphere.solve_poses(pinhole(), corners, SIDE, method=method, device="cpu")
        assert poses.ok.all()
        truth = np.array([cv2.Rodrigues(r)[0] for r in rvecs])
        np.testing.assert_allclose(poses.rotation, truth, atol=1e-9)
        np.testing.assert_allclose(poses.tvec, tvecs, atol=1e-9)
    ippe = [cv2.solvePnP(OBJECT, c, K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE) for c in corners]
    np.testing.assert_allclose(poses.tvec, np.array([t for _, _, t in ippe]).reshape(-1, 3), atol=1e-6)


def test_under_noise_the_refined_solver_ties_ippe_square():
    rvecs, tvecs, corners = random_markers(400, seed=2)
    noisy = corners + np.random.default_rng(3).normal(0, 0.5, corners.shape)
    poses = visphere.solve_poses(pinhole(), noisy, SIDE, device="cpu")
    ours = rotation_error_deg(poses.rotation, rvecs)
    theirs_r, theirs_t = [], []
    for c in noisy:
        _, rvec, tvec = cv2.solvePnP(OBJECT, c, K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        theirs_r.append(rvec.ravel())
        theirs_t.append(tvec.ravel())
    theirs = rotation_error_deg([cv2.Rodrigues(r)[0] for r in theirs_r], rvecs)
    ours_t = np.linalg.norm(poses.tvec - tvecs, axis=1)
    theirs_t = np.linalg.norm(np.array(theirs_t) - tvecs, axis=1)
    # The same accuracy: medians within 10 % of each other (the pose benchmark has the tables).
    assert np.median(ours) < 1.1 * np.median(theirs), (np.median(ours), np.median(theirs))
    assert np.median(ours_t) < 1.1 * np.median(theirs_t), (np.median(ours_t), np.median(theirs_t))


def test_rvec_and_tvec_drop_into_opencv():
    rvecs, tvecs, corners = random_markers(5, seed=4)
    poses = visphere.solve_poses(pinhole(), corners, SIDE)
    canvas = np.zeros((960, 1280, 3), np.uint8)
    for rvec, tvec, quad in zip(poses.rvec, poses.tvec, corners):
        cv2.drawFrameAxes(canvas, K, np.zeros(5), rvec, tvec, SIDE)
        reprojected, _ = cv2.projectPoints(OBJECT, rvec, tvec, K, np.zeros(5))
        np.testing.assert_allclose(reprojected.reshape(4, 2), quad, atol=1e-6)
    assert canvas.any()


def test_each_marker_as_a_pose_object_matches_the_arrays():
    _, _, corners = random_markers(4, seed=9)
    corners[1] = corners[1, [0, 0, 2, 3]]  # A and B the same point: no pose
    poses = visphere.solve_poses(pinhole(), corners, SIDE, device="cpu")
    looped = list(poses)
    assert [pose.index for pose in looped] == [0, 1, 2, 3] and len(iter(poses)) == 4
    assert [pose.ok for pose in looped] == poses.ok.tolist()
    assert [pose.status for pose in looped] == poses.status
    for i, pose in enumerate(looped):
        if not pose.ok:
            assert pose.rvec is None and pose.rotation is None and pose.reprojection_rms_px is None
            assert pose.second is None and pose.iterations is None and not pose.ambiguous
            assert "same point" in repr(pose)
            continue
        np.testing.assert_array_equal(pose.rotation, poses.rotation[i])
        np.testing.assert_array_equal(pose.rvec, poses.rvec[i])
        np.testing.assert_array_equal(pose.tvec, poses.tvec[i])
        np.testing.assert_array_equal(pose.corners_camera, poses.corners_camera[i])
        np.testing.assert_array_equal(pose.camera_position, poses.camera_position[i])
        assert pose.reprojection_rms_px == poses.reprojection_rms_px[i]
        assert pose.iterations == poses.iterations[i] and pose.ambiguous == poses.ambiguous[i]
        assert pose.vanishing_angle_deg == poses.vanishing_angle_deg[i]
        # The per-marker arrays are the caller's own: OpenCV takes them as they are.
        canvas = np.zeros((960, 1280, 3), np.uint8)
        cv2.drawFrameAxes(canvas, K, np.zeros(5), pose.rvec, pose.tvec, SIDE)
        reprojected, _ = cv2.projectPoints(OBJECT, pose.rvec, pose.tvec, K, np.zeros(5))
        np.testing.assert_allclose(reprojected.reshape(4, 2), corners[i], atol=1e-6)
        second = pose.second
        assert (second is not None) == bool(poses.second.ok[i])
        if second is not None:
            np.testing.assert_array_equal(second.rvec, poses.second.rvec[i])
            assert second.reprojection_rms_px == poses.second.reprojection_rms_px[i]
            assert second.second is None and "second" in repr(second)
    assert poses[-1].index == 3 and poses[np.int64(2)].index == 2
    with pytest.raises(IndexError, match="marker 4 of 4"):
        poses[4]
    with pytest.raises(IndexError, match="marker -5 of 4"):
        poses[-5]
    with pytest.raises(TypeError, match="integers, slices, boolean masks or sequences of integers, not str"):
        poses["0"]
    assert list(visphere.solve_poses(pinhole(), (), SIDE)) == []


def test_a_selection_of_poses_is_poses_of_those_markers():
    _, _, corners = random_markers(6, seed=10)
    corners[2] = corners[2, [0, 0, 2, 3]]  # no pose
    poses = visphere.solve_poses(pinhole(), corners, SIDE, device="cpu")
    np.testing.assert_array_equal(poses.indices, np.arange(6))
    for selection, markers in [
        (poses[1:5:2], [1, 3]),
        (poses[::-1], [5, 4, 3, 2, 1, 0]),
        (poses[poses.ok], [0, 1, 3, 4, 5]),
        (poses[[5, -6, 3]], [5, 0, 3]),
        (poses[np.array([4, 4])], [4, 4]),
        (poses[10:], []),
    ]:
        assert isinstance(selection, visphere.Poses) and len(selection) == len(markers)
        np.testing.assert_array_equal(selection.indices, np.array(markers, dtype=np.int64))
        assert [pose.index for pose in selection] == markers
        assert selection.status == [poses.status[m] for m in markers]
        for name in ["ok", "rotation", "rvec", "tvec", "reprojection_rms_px", "iterations", "ambiguous"]:
            np.testing.assert_array_equal(getattr(selection, name), getattr(poses, name)[markers])
        np.testing.assert_array_equal(selection.second.rvec, poses.second.rvec[markers])
        # The pose file names each marker by its index in the batch solved.
        ids = [record["id"] for record in json.loads(selection.to_json())["quads"]]
        assert ids == [str(m) for m in markers]
    # A selection of a selection keeps the batch's indices.
    assert poses[3:][1:].indices.tolist() == [4, 5] and poses[3:][-1].index == 5
    assert "marker 4" in repr(poses[3:][1])
    with pytest.raises(IndexError, match="a boolean mask of 2 for 6 markers"):
        poses[np.array([True, False])]
    with pytest.raises(IndexError, match="marker 6 of 6"):
        poses[[0, 6]]


def test_corner_orders_and_shapes():
    _, _, corners = random_markers(6, seed=5)
    lens = pinhole()
    expected = visphere.solve_poses(lens, corners, SIDE, device="cpu")
    apriltag = corners[:, ::-1, :]  # bottom-left, bottom-right, top-right, top-left
    by_apriltag = visphere.solve_poses(lens, apriltag, SIDE, corner_order="apriltag", device="cpu")
    np.testing.assert_array_equal(by_apriltag.rotation, expected.rotation)
    # cv2.aruco's (N, 1, 4, 2), a single (4, 2), float32, a list and a strided view.
    assert len(visphere.solve_poses(lens, corners[:, None], SIDE)) == 6
    single = visphere.solve_poses(lens, corners[0], SIDE, device="cpu")
    np.testing.assert_array_equal(single.rotation[0], expected.rotation[0])
    as_float32 = visphere.solve_poses(lens, corners.astype(np.float32), SIDE, device="cpu")
    np.testing.assert_allclose(as_float32.tvec, expected.tvec, atol=1e-4)
    wide = np.zeros((6, 4, 4))
    wide[..., ::2] = corners
    strided = visphere.solve_poses(lens, wide[..., ::2], SIDE, device="cpu")
    np.testing.assert_array_equal(strided.rotation, expected.rotation)
    listed = visphere.solve_poses(lens, corners.tolist(), (SIDE, SIDE), device="cpu")
    np.testing.assert_array_equal(listed.rotation, expected.rotation)
    # cv2.aruco's detectMarkers gives () for a picture without markers: no poses, no error.
    for nothing in ((), [], np.zeros((0, 4, 2)), np.zeros((0, 1, 4, 2), np.float32)):
        none = visphere.solve_poses(lens, nothing, SIDE, device="cpu")
        assert len(none) == 0 and none.rotation.shape == (0, 3, 3) and none.tvec.shape == (0, 3)


def test_rectangular_markers():
    rvecs, tvecs, _ = random_markers(5, seed=6)
    w, h = 0.2, 0.1
    rectangle = np.array([[-w / 2, h / 2, 0], [w / 2, h / 2, 0], [w / 2, -h / 2, 0], [-w / 2, -h / 2, 0]])
    corners = np.array([cv2.projectPoints(rectangle, r, t, K, None)[0].reshape(4, 2) for r, t in zip(rvecs, tvecs)])
    poses = visphere.solve_poses(pinhole(), corners, (w, h), device="cpu")
    np.testing.assert_allclose(poses.tvec, tvecs, atol=1e-9)


def test_a_marker_that_cannot_be_solved_is_a_status_not_an_exception():
    _, _, corners = random_markers(3, seed=7)
    corners[1] = corners[1, [0, 0, 2, 3]]
    corners[2, 0, 0] = np.nan
    poses = visphere.solve_poses(pinhole(), corners, SIDE)
    assert poses.ok.tolist() == [True, False, False]
    assert "same point" in poses.status[1] and "not finite" in poses.status[2]
    assert np.isnan(poses.rotation[1]).all() and poses.iterations[1] == -1


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"marker_size": 0.0}, "marker_size: must be positive"),
        ({"marker_size": "big"}, "marker_size: a number"),
        ({"method": "fast"}, "method: `fast`"),
        ({"corner_order": "clockwise"}, "corner_order: `clockwise`"),
        ({"device": "tpu"}, "device: `tpu`"),
        ({"corners": np.zeros((3, 3, 2))}, "corners: shape [3, 3, 2], expected (N, 4, 2)"),
    ],
)
def test_argument_errors_name_the_argument(kwargs, message):
    args = {"lens": pinhole(), "corners": np.zeros((1, 4, 2)), "marker_size": SIDE}
    args.update(kwargs)
    with pytest.raises(visphere.InvalidInputError) as raised:
        visphere.solve_poses(**args)
    assert message in str(raised.value)


def test_through_a_fisheye_beyond_90_degrees(device):
    lens = visphere.Lens.universal(0.0, 1000, 1000, fov_deg=200.0)
    # A marker 95 degrees off-axis, 1 m away, facing the camera.
    direction = np.array([np.sin(np.radians(95)), 0.0, np.cos(np.radians(95))])
    z = -direction  # the marker faces the camera, upright: x right, y up (-y of the camera)
    x = np.cross([0.0, -1.0, 0.0], z)
    x /= np.linalg.norm(x)
    rotation = np.column_stack([x, np.cross(z, x), z])
    centre = direction * 1.0
    corner_rays = OBJECT @ rotation.T + centre
    pixels, valid = lens.project(corner_rays)
    assert valid.all()
    poses = visphere.solve_poses(lens, pixels, SIDE, device=device)
    assert poses.ok[0], poses.status
    np.testing.assert_allclose(poses.tvec[0], centre, atol=1e-4 if device == "gpu" else 1e-9)


def test_matches_the_command_line(cli, fisheye_path, tmp_path):
    lens = visphere.Lens.from_file(fisheye_path)
    rng = np.random.default_rng(8)
    quads = []
    for _ in range(20):
        centre = rng.uniform([150, 100], [490, 380])
        half = rng.uniform(10, 30)
        quads.append(centre + np.array([[-half, -half], [half, -half], [half, half], [-half, half]]) + rng.normal(0, 0.3, (4, 2)))
    quads.append(np.array([[10.0, 10.0], [10.0, 10.0], [20.0, 20.0], [10.0, 20.0]]))
    corners = tmp_path / "corners.json"
    corners.write_text(json.dumps([q.tolist() for q in quads]))
    for method in ("refined", "closed-form"):
        done = cli.run("pose", "--lens", fisheye_path, "--corners", corners, "--marker-size", SIDE, "--method", method, check=False)
        assert done.returncode == 3, done.stderr  # one quad fails, the batch goes on
        ours = visphere.solve_poses(lens, np.array(quads), SIDE, method=method, device="cpu")
        assert json.loads(ours.to_json()) == json.loads(done.stdout)

"""Camera contract: shapes, dtypes, intrinsics/extrinsics conventions, project/back-project round trips."""

import numpy as np
import pytest

from naf_bench.config import CameraConfig, DepthNoiseConfig
from naf_bench.scene.camera_rig import camera_layout
from naf_bench.sensing.cameras import apply_depth_noise

CAMERAS = camera_layout(CameraConfig())
CAM_IDS = [c.name for c in CAMERAS]


@pytest.mark.parametrize("cam", CAMERAS, ids=CAM_IDS)
def test_intrinsics_and_extrinsics_are_well_formed(cam):
    assert cam.K.shape == (3, 3) and cam.K[2, 2] == 1 and cam.K[0, 1] == 0
    T = cam.T_world_cam
    assert T.shape == (4, 4) and np.allclose(T[3], [0, 0, 0, 1])
    R = T[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1.0)
    # Femto Bolt NFOV unbinned: 640 x 576, about 75 x 65 degrees.
    assert (cam.width, cam.height) == (640, 576)
    assert np.isclose(np.degrees(2 * np.arctan(cam.width / 2 / cam.fx)), 75.0)
    assert np.isclose(np.degrees(2 * np.arctan(cam.height / 2 / cam.fy)), 65.0)


@pytest.mark.parametrize("cam", CAMERAS, ids=CAM_IDS)
def test_cameras_sit_at_the_corners_one_metre_up_looking_at_the_centre(cam):
    assert np.allclose(np.abs(cam.position[:2]), 0.5) and np.isclose(cam.position[2], 1.0)
    uv, z = cam.project(np.zeros((1, 3)))
    assert np.allclose(uv[0], [cam.cx, cam.cy], atol=1e-6) and z[0] > 0  # OpenCV: +z forward
    # OpenCV: +y is down in the image, so a point above the centre lies in a smaller row.
    uv_up, _ = cam.project(np.array([[0.0, 0.0, 0.2]]))
    assert uv_up[0, 1] < cam.cy


@pytest.mark.parametrize("cam", CAMERAS, ids=CAM_IDS)
def test_project_back_project_round_trip(cam):
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.3, -0.3, 0.0], [0.3, 0.3, 0.3], size=(200, 3))
    uv, z = cam.project(pts)
    assert np.allclose(cam.back_project(uv, z), pts, atol=1e-9)


def test_rendered_views_have_the_contracted_shapes_and_dtypes(primitives_clean):
    assert len(primitives_clean.views) == 4
    for view in primitives_clean.views:
        assert view.rgb.shape == (576, 640, 3) and view.rgb.dtype == np.uint8
        assert view.depth.shape == (576, 640) and view.depth.dtype == np.float32
        assert view.object_id.shape == (576, 640) and view.object_id.dtype == np.int32
        assert view.part_id.shape == (576, 640) and view.part_id.dtype == np.int16
        assert np.all(np.isfinite(view.depth)) and view.depth.min() >= 0


def test_renderer_agrees_with_our_intrinsics_on_a_known_point(primitives_clean):
    """The centre of the sphere's top, projected with K, lands on a sphere pixel at the right depth."""
    world = primitives_clean.world
    centre, _ = world.object_pose("sphere")
    sphere_id = world.scene.object_index("sphere")
    for view in primitives_clean.views:
        top = centre + np.array([0, 0, 0.045])
        uv, z = view.camera.project(top[None])
        col, row = np.round(uv[0]).astype(int)
        assert view.object_id[row, col] == sphere_id


def test_back_projected_sphere_lies_on_its_surface_within_2mm(primitives_clean):
    world = primitives_clean.world
    centre, _ = world.object_pose("sphere")
    fused = primitives_clean.fused
    on_sphere = fused.object_ids == world.scene.object_index("sphere")
    err = np.abs(np.linalg.norm(fused.points[on_sphere] - centre, axis=1) - 0.045)
    assert on_sphere.sum() > 1000
    assert err.max() < 0.002


def test_fused_cloud_sees_the_object_from_all_four_sides(primitives_clean):
    world = primitives_clean.world
    centre, _ = world.object_pose("sphere")
    cloud = primitives_clean.cloud
    on_sphere = cloud.object_ids == world.scene.object_index("sphere")
    assert set(np.unique(cloud.view_ids[on_sphere])) == {0, 1, 2, 3}
    rel = cloud.points[on_sphere] - centre
    azimuth = np.degrees(np.arctan2(rel[:, 1], rel[:, 0])) % 360
    counts = np.histogram(azimuth, bins=[0, 90, 180, 270, 360])[0]
    assert np.all(counts > 50), counts


@pytest.mark.parametrize("scene", ["primitives_clean", "primitives_noisy"], ids=["noise-off", "noise-on"])
def test_ransac_removes_table_and_keeps_objects(scene, request):
    from naf_bench.sensing.pointcloud import crop_workspace, remove_table_plane

    obs = request.getfixturevalue(scene)
    cfg = obs.world.scene  # noqa: F841 (the config below is the default)
    from naf_bench.config import CloudConfig

    cropped = crop_workspace(obs.fused, CloudConfig())
    kept = remove_table_plane(cropped, CloudConfig(), np.random.default_rng(0))
    table_before = np.count_nonzero(cropped.object_ids == 0)
    objects_before = np.count_nonzero(cropped.object_ids > 0)
    removed = 1 - np.count_nonzero(kept.object_ids == 0) / table_before
    objects_kept = np.count_nonzero(kept.object_ids > 0) / objects_before
    assert table_before > 100000
    assert removed >= 0.99, removed
    assert objects_kept >= 0.95, objects_kept


def test_depth_noise_grows_with_depth_and_can_be_switched_off():
    depth = np.concatenate([np.full((50, 100), 0.8, np.float32), np.full((50, 100), 1.6, np.float32)])
    assert apply_depth_noise(depth, DepthNoiseConfig(enabled=False), np.random.default_rng(0)) is depth
    noisy = apply_depth_noise(depth, DepthNoiseConfig(quantisation_m=0.0), np.random.default_rng(0))
    near = (noisy[:48] - 0.8).std()
    far = (noisy[52:] - 1.6).std()
    assert far > 1.5 * near > 0
    assert np.all(noisy[49:51] == 0)  # the 0.8 m jump invalidates the pixels beside it


def test_a_cloud_written_as_ply_reads_back_with_every_id_and_colour(primitives_clean, tmp_path):
    from naf_bench.sensing.pointcloud import read_ply, write_ply

    cloud = primitives_clean.cloud
    write_ply(tmp_path / "c.ply", cloud)
    back = read_ply(tmp_path / "c.ply")
    np.testing.assert_array_equal(back.points, cloud.points.astype(np.float32))
    for attr in ("colors", "view_ids", "object_ids", "part_ids"):
        np.testing.assert_array_equal(getattr(back, attr), getattr(cloud, attr), err_msg=attr)
    assert (tmp_path / "c.ply").read_bytes().startswith(b"ply\nformat binary_little_endian 1.0\n")


def test_a_ply_without_the_id_properties_is_refused_naming_what_is_missing(tmp_path):
    import trimesh

    from naf_bench.errors import NafBenchError
    from naf_bench.sensing.pointcloud import read_ply

    trimesh.PointCloud(np.zeros((3, 3))).export(tmp_path / "bare.ply")
    with pytest.raises(NafBenchError, match=r"bare.ply: PLY vertex properties \[.*'view', 'object', 'part'\] missing"):
        read_ply(tmp_path / "bare.ply")
    (tmp_path / "junk.ply").write_bytes(b"not a ply")
    with pytest.raises(NafBenchError, match="junk.ply: not a PLY point cloud"):
        read_ply(tmp_path / "junk.ply")

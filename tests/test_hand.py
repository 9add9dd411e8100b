"""The torch hand: FK against MuJoCo, 6D rotations, query points, and the three energies."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from naf_bench.errors import NafBenchError
from naf_bench.hand import constants as C
from naf_bench.hand.config import HandConfig
from naf_bench.hand.energies import (
    joint_limit_violation,
    penetration_depth,
    penetration_energy,
    pose_energy,
    self_penetration_energy,
    signed_distance,
)
from naf_bench.hand.mjcf import hand_joint_ranges, hand_spec, hand_xml
from naf_bench.hand.model import N_PARAMS, HandModel, matrix_to_rotation_6d, rotation_6d_to_matrix
from naf_bench.hand.surface import link_weights


@pytest.fixture(scope="module")
def hand64() -> HandModel:
    return HandModel(dtype=torch.float64)


@pytest.fixture(scope="module")
def hand32() -> HandModel:
    return HandModel()


def _random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    q *= np.sign(np.linalg.det(q))[:, None, None]
    return q


def _mujoco_link_poses(model, data, names):
    return np.array([data.body(n).xpos for n in names]), np.array([data.body(n).xmat.reshape(3, 3) for n in names])


# -- the MJCF and its names -------------------------------------------------------------


def test_package_hand_has_24_joints_20_actuators_and_our_names():
    model = mujoco.MjModel.from_xml_string(hand_xml())
    assert model.njnt == 24 and model.nu == 20
    names = {model.joint(i).name for i in range(model.njnt)}
    assert names == set(C.HAND_JOINTS) | set(C.WRIST_JOINTS)
    bodies = {model.body(i).name for i in range(model.nbody)}
    assert set(C.HAND_LINKS) <= bodies and C.HAND_ROOT_BODY in bodies
    assert {model.actuator(i).name for i in range(model.nu)} >= set(C.HAND_ACTUATORS)
    for finger, joints in C.FINGER_JOINTS.items():
        assert all(j.split(":")[1].lower().startswith(finger) for j in joints)
    assert len(C.HAND_JOINTS) == 22 and len(C.ACTUATED_JOINTS) == 18
    # the coupling constants are the MJCF's own tendon
    t = model.tendon("robot0:T_FFJ1c").id
    adr, num = model.tendon_adr[t], model.tendon_num[t]
    coefs = model.wrap_prm[adr : adr + num]
    assert sorted(np.abs(coefs).round(5)) == sorted([C.COUPLING_COEF_J0, C.COUPLING_COEF_J1])
    assert np.allclose(model.tendon_range[t], [-C.COUPLING_SLACK_M, C.COUPLING_SLACK_M])


def test_wrist_lock_removes_the_wrist_and_rejects_out_of_range_angles():
    model = hand_spec().compile()
    assert model.njnt == 22 and model.nu == 18
    with pytest.raises(NafBenchError, match="outside the joint range"):
        hand_spec((1.0, 0.0))


# -- forward kinematics -----------------------------------------------------------------


@pytest.mark.parametrize("wrist_lock", [(0.0, 0.0), (-0.3, 0.4)], ids=["wrist-zero", "wrist-flexed"])
def test_torch_fk_matches_mujoco_on_every_link(wrist_lock):
    """100 random joint configurations and palm poses: every link within 1e-5 m (and its rotation)."""
    hand = HandModel(HandConfig(n_query_points=10), wrist_lock_rad=wrist_lock, dtype=torch.float64)
    # reference: the package's own 24-joint MJCF, wrist joints set to the lock angles, mount posed at random
    model = mujoco.MjModel.from_xml_string(hand_xml())
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    ranges = hand_joint_ranges()
    q = rng.uniform(ranges[:, 0], ranges[:, 1], size=(100, 22))
    rots = _random_rotations(rng, 100)
    positions, rotations, roots = [], [], []
    mount = model.body(C.HAND_MOUNT_BODY).id
    for k in range(100):
        for name, value in zip(C.HAND_JOINTS, q[k]):
            data.joint(name).qpos[0] = value
        for name, value in zip(C.WRIST_JOINTS, wrist_lock):
            data.joint(name).qpos[0] = value
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rots[k].reshape(9))
        model.body_pos[mount] = rng.uniform(-1, 1, 3)
        model.body_quat[mount] = quat
        mujoco.mj_kinematics(model, data)
        pos, rot = _mujoco_link_poses(model, data, C.HAND_LINKS)
        positions.append(pos)
        rotations.append(rot)
        roots.append((pos[0], rot[0]))
    params = hand.pack(
        torch.tensor(np.array([r[0] for r in roots])),
        torch.tensor(np.array([r[1] for r in roots])),
        torch.tensor(q),
    )
    # pack() keeps joints 1% inside their limits (E_pose's soft limits); set the exact angles
    params[:, 9:] = hand.raw_from_joint_values(torch.tensor(q), margin=1e-12)
    state = hand.forward(params)
    assert torch.allclose(state.joints, torch.tensor(q), atol=1e-9)
    assert np.abs(state.link_pos.numpy() - np.array(positions)).max() < 1e-5
    assert np.abs(state.link_rot.numpy() - np.array(rotations)).max() < 1e-5


def test_query_points_move_with_their_links(hand64):
    rng = np.random.default_rng(3)
    model = hand_spec().compile()
    data = mujoco.MjData(model)
    q = rng.uniform(hand_joint_ranges()[:, 0], hand_joint_ranges()[:, 1])
    for name, value in zip(C.HAND_JOINTS, q):
        data.joint(name).qpos[0] = value
    mujoco.mj_kinematics(model, data)
    pos, rot = _mujoco_link_poses(model, data, C.HAND_LINKS)
    params = hand64.pack(torch.tensor(pos[:1]), torch.tensor(rot[:1]), torch.tensor(q[None]))
    params[:, 9:] = hand64.raw_from_joint_values(torch.tensor(q[None]), margin=1e-12)
    points = hand64.query_points(hand64.forward(params))[0].numpy()
    link = hand64.query_link.numpy()
    expected = np.einsum("nij,nj->ni", rot[link], hand64.query_local.numpy()) + pos[link]
    assert np.abs(points - expected).max() < 1e-9


# -- parameters -----------------------------------------------------------------------------


def test_rotation_6d_round_trips_with_rotation_matrices():
    rng = np.random.default_rng(0)
    rot = torch.tensor(_random_rotations(rng, 200))
    back = rotation_6d_to_matrix(matrix_to_rotation_6d(rot))
    assert torch.allclose(back, rot, atol=1e-12)
    # any 6 numbers give a proper rotation, and that rotation's 6D maps back to it
    r6 = torch.tensor(rng.normal(size=(200, 6)))
    mat = rotation_6d_to_matrix(r6)
    assert torch.allclose(mat.transpose(-1, -2) @ mat, torch.eye(3, dtype=mat.dtype).expand(200, 3, 3), atol=1e-12)
    assert torch.allclose(torch.linalg.det(mat), torch.ones(200, dtype=mat.dtype), atol=1e-12)
    assert torch.allclose(rotation_6d_to_matrix(matrix_to_rotation_6d(mat)), mat, atol=1e-12)


def test_sigmoid_keeps_joints_within_limits_and_inverts(hand64):
    raw = torch.linspace(-30, 30, 61, dtype=torch.float64)[:, None].expand(61, 22)
    q = hand64.joint_values(raw)
    assert bool((q >= hand64.lower).all() and (q <= hand64.upper).all())
    mid = hand64.lower + 0.3 * (hand64.upper - hand64.lower)
    assert torch.allclose(hand64.joint_values(hand64.raw_from_joint_values(mid[None])), mid[None], atol=1e-12)
    t, r, j = hand64.unpack(hand64.pack(torch.ones(1, 3), torch.eye(3)[None], mid[None]))
    assert torch.allclose(t, torch.ones(1, 3, dtype=t.dtype)) and torch.allclose(r, torch.eye(3, dtype=r.dtype)[None])
    assert torch.allclose(j, mid[None], atol=1e-12)


def test_bad_parameters_are_refused(hand32):
    with pytest.raises(NafBenchError, match=f"\\(B, {N_PARAMS}\\)"):
        hand32.forward(torch.zeros(2, 30))
    state = hand32.forward(torch.zeros(1, N_PARAMS))
    with pytest.raises(NafBenchError, match="scene points"):
        penetration_energy(hand32, state, torch.zeros(5, 2))


# -- query points ------------------------------------------------------------------------------


def test_query_points_are_deterministic_and_seed_dependent(hand32):
    from naf_bench.config import BenchConfig
    from naf_bench.hand.model import hand_model_for

    again = hand_model_for(BenchConfig())
    assert torch.equal(again.query_local, hand32.query_local) and torch.equal(again.query_link, hand32.query_link)
    other = HandModel(rng=np.random.default_rng(1))
    assert not torch.equal(other.query_local, hand32.query_local)


def test_query_points_follow_area_times_weight(hand32):
    cfg = hand32.cfg
    geometry = hand32.geometry
    assert hand32.query_local.shape == (cfg.n_query_points, 3)
    weights = link_weights(geometry, cfg)
    area = np.zeros(len(geometry.link_names))
    for mesh in geometry.meshes:
        tri = mesh.vertices[mesh.faces]
        area[mesh.link] += 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    counts = np.bincount(hand32.query_link.numpy(), minlength=len(area))
    expected = cfg.n_query_points * area * weights / (area * weights).sum()
    assert np.all(np.abs(counts - expected) <= 1.0)
    names = geometry.link_names
    density = counts / np.where(area > 0, area, np.inf)
    palm = density[names.index(C.HAND_ROOT_BODY)]
    assert density[names.index("robot0:ffdistal")] / palm == pytest.approx(4.0, rel=0.1)
    assert density[names.index("robot0:mfmiddle")] / palm == pytest.approx(3.2, rel=0.1)


def _inside_some_triangle(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """For each point: does it lie on one of the triangles (in its plane, barycentric coordinates in [0, 1])?"""
    tri = vertices[faces]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    normal = np.cross(e1, e2)
    g11, g12, g22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    det = g11 * g22 - g12 * g12
    found = np.zeros(len(points), dtype=bool)
    for k, p in enumerate(points):
        r = p - tri[:, 0]
        plane = np.abs((r * normal).sum(1)) / np.linalg.norm(normal, axis=1)
        d1, d2 = (r * e1).sum(1), (r * e2).sum(1)
        u, v = (g22 * d1 - g12 * d2) / det, (g11 * d2 - g12 * d1) / det
        found[k] = bool(np.any((plane < tol) & (u >= -tol) & (v >= -tol) & (u + v <= 1 + tol)))
    return found


def test_query_points_lie_on_the_visual_surface(hand64):
    """All 500 points sit on the visual meshes (within 1e-9 m of a triangle), and every meshed link carries some."""
    geometry, links, local = hand64.geometry, hand64.query_link.numpy(), hand64.query_local.numpy()
    assert len(local) == len(links) == hand64.cfg.n_query_points == 500
    mesh_of = {mesh.link: mesh for mesh in geometry.meshes}
    assert len(mesh_of) == len(geometry.meshes), "one visual mesh a link"
    assert set(links.tolist()) == set(mesh_of), "query points on links without a visual mesh, or meshed links without points"
    for link, mesh in mesh_of.items():
        on = links == link
        inside = _inside_some_triangle(local[on], mesh.vertices, mesh.faces)
        assert inside.all(), f"{mesh.name}: {int((~inside).sum())} of {int(on.sum())} points off the surface"


# -- energies ------------------------------------------------------------------------------------


def _canonical(hand, joints=None, batch=1):
    joints = torch.zeros(batch, 22, dtype=hand.dtype) if joints is None else joints
    return hand.forward(hand.pack(torch.zeros(batch, 3), torch.eye(3).expand(batch, 3, 3), joints))


def test_signed_distance_matches_mujoco_geom_distances(hand64):
    """Our SDF against MuJoCo's own distance between a tiny probe sphere and every hand collision geom."""
    probe_r = 1e-4
    spec = hand_spec()
    probe = spec.worldbody.add_body(name="probe", mocap=True)
    probe.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[probe_r, 0, 0], contype=0, conaffinity=0)
    model = spec.compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(11)
    q = rng.uniform(hand_joint_ranges()[:, 0], hand_joint_ranges()[:, 1])
    for name, value in zip(C.HAND_JOINTS, q):
        data.joint(name).qpos[0] = value
    mujoco.mj_kinematics(model, data)
    palm = data.body(C.HAND_ROOT_BODY)
    geoms = [model.geom(n).id for n in hand64.geometry.primitives.names if "#" not in n]  # all but the forearm's stand-in
    # probe points around the fingers and palm, at least 6 cm from the forearm (approximated by cylinders)
    local = rng.uniform([-0.06, -0.04, 0.04], [0.1, 0.03, 0.23], size=(500, 3))
    points = local @ palm.xmat.reshape(3, 3).T + palm.xpos
    reference = []
    for p in points:
        data.mocap_pos[0] = p
        mujoco.mj_kinematics(model, data)
        reference.append(min(mujoco.mj_geomDistance(model, data, model.geom("probe").id, g, 1.0, None) for g in geoms) + probe_r)
    params = hand64.pack(torch.tensor(palm.xpos[None]), torch.tensor(palm.xmat.reshape(1, 3, 3)), torch.tensor(q[None]))
    params[:, 9:] = hand64.raw_from_joint_values(torch.tensor(q[None]), margin=1e-12)
    ours = signed_distance(hand64, hand64.forward(params), torch.tensor(points))[0].numpy()
    reference = np.array(reference)
    near = reference < 0.06  # beyond that the forearm's stand-in may be the nearest shape
    assert (reference < 0).sum() > 10 and (near & (reference > 0)).sum() > 10  # both sides exercised
    assert np.abs(ours - reference)[near].max() < 1e-6


def test_penetration_is_zero_outside_and_positive_inside(hand64):
    state = _canonical(hand64)
    p = hand64.geometry.primitives

    def world(local, link):
        return hand64.points_on_links(state, torch.as_tensor(local), torch.as_tensor(link))[0]

    capsule_mid = world((p.capsule_a + p.capsule_b) / 2, p.capsule_link)
    centres = torch.cat([capsule_mid, world(p.box_centre, p.box_link), world(p.cylinder_centre, p.cylinder_link)])
    depth = penetration_depth(hand64, state, centres)[0]
    assert bool((depth > 0).all())
    # a point on a capsule's axis is as deep as the capsule's radius, or deeper where another primitive holds it
    assert bool((depth[: len(capsule_mid)] >= torch.tensor(p.capsule_radius) - 1e-9).all())
    far = torch.tensor([[1.0, 0.0, 0.0], [0.0, -0.5, 0.1], [0.0, 0.0, 2.0]], dtype=torch.float64)
    assert float(penetration_energy(hand64, state, far)[0]) == 0.0
    # just outside each capsule, normal to its axis
    axis = world(p.capsule_b, p.capsule_link) - world(p.capsule_a, p.capsule_link)
    normal = torch.linalg.cross(axis, torch.tensor([[1.0, 0.3, 0.2]], dtype=torch.float64).expand_as(axis))
    normal = normal / normal.norm(dim=-1, keepdim=True)
    outside = capsule_mid + normal * (torch.tensor(p.capsule_radius)[:, None] + 0.002)
    sdf = signed_distance(hand64, state, outside)[0]
    in_neighbour = sdf < 0  # a point beside one link may sit inside another (the palm, a neighbouring finger)
    assert int((~in_neighbour).sum()) >= len(outside) // 2
    depth = penetration_depth(hand64, state, outside)[0]
    assert bool((depth[~in_neighbour] == 0).all()) and bool((depth[in_neighbour] > 0).all())


def test_culled_penetration_equals_the_full_evaluation(hand32):
    rng = np.random.default_rng(5)
    state = hand32.forward(torch.tensor(rng.normal(size=(3, N_PARAMS)) * 0.05, dtype=torch.float32))
    cloud = torch.tensor(rng.uniform(-0.25, 0.25, size=(2000, 3)), dtype=torch.float32)
    full = (-signed_distance(hand32, state, cloud)).clamp_min(0.0)
    assert float(full.sum()) > 0
    assert torch.allclose(penetration_depth(hand32, state, cloud), full, atol=1e-6)
    per_hand = cloud[None].expand(3, -1, -1).contiguous()
    assert torch.allclose(penetration_depth(hand32, state, per_hand), full, atol=1e-6)


def test_self_penetration_is_zero_open_and_positive_when_fingers_cross(hand64):
    names = C.HAND_JOINTS
    assert float(self_penetration_energy(hand64, _canonical(hand64))[0]) == 0.0
    crossed = torch.zeros(1, 22, dtype=torch.float64)
    crossed[0, names.index("robot0:FFJ3")] = -0.349  # index and middle abducted towards each other
    crossed[0, names.index("robot0:MFJ3")] = 0.349
    spread = torch.zeros(1, 22, dtype=torch.float64)
    spread[0, names.index("robot0:FFJ3")] = 0.349  # index abducted away from the middle finger
    assert float(self_penetration_energy(hand64, _canonical(hand64, crossed))[0]) > 0
    assert float(self_penetration_energy(hand64, _canonical(hand64, spread))[0]) == 0.0
    fist = torch.zeros(1, 22, dtype=torch.float64)
    for name in ("robot0:FFJ2", "robot0:FFJ1", "robot0:MFJ2", "robot0:MFJ1"):
        fist[0, names.index(name)] = 1.5  # curled fingers fold over the palm without touching each other
    assert float(self_penetration_energy(hand64, _canonical(hand64, fist))[0]) == 0.0


def test_pose_energy_is_zero_inside_the_soft_limits_and_grows_beyond(hand64):
    inside = _canonical(hand64, hand64.lower + 0.5 * (hand64.upper - hand64.lower)[None])
    assert float(pose_energy(hand64, inside)[0]) == 0.0
    at_limits = _canonical(hand64, hand64.lower[None].clone())  # pack() stops 1% inside: still zero
    assert float(pose_energy(hand64, at_limits)[0]) < 1e-9
    params = torch.zeros(1, N_PARAMS, dtype=torch.float64)
    params[0, 3], params[0, 7] = 1.0, 1.0
    params[0, 9] = 8.0
    params[0, 10] = -6.0
    bound = np.log(99.0)
    assert float(pose_energy(hand64, hand64.forward(params))[0]) == pytest.approx(8.0 - bound + 6.0 - bound)
    q = torch.stack([hand64.lower - 0.1, hand64.upper + 0.2])
    assert torch.allclose(joint_limit_violation(hand64, q), torch.tensor([2.2, 4.4], dtype=torch.float64))


def _gradcheck_params(hand, rng, batch=2):
    params = torch.tensor(rng.normal(size=(batch, N_PARAMS)) * 0.5, dtype=torch.float64)
    params[:, :3] = torch.tensor(rng.uniform(-0.01, 0.01, size=(batch, 3)))
    params[:, 3:9] = torch.tensor([1.0, 0.1, 0.0, 0.0, 1.0, 0.1])
    return params.requires_grad_(True)


@pytest.mark.parametrize("energy", ["pen", "spen", "pose"])
def test_energy_gradients_match_finite_differences(energy):
    hand = HandModel(HandConfig(n_query_points=20), dtype=torch.float64)
    rng = np.random.default_rng({"pen": 1, "spen": 2, "pose": 3}[energy])
    params = _gradcheck_params(hand, rng)
    cloud = torch.tensor(rng.uniform([-0.05, -0.03, -0.02], [0.07, 0.03, 0.2], size=(60, 3)), dtype=torch.float64)
    if energy == "spen":
        names = C.HAND_JOINTS
        with torch.no_grad():  # fingers abducted into each other so that pairs are active
            params[:, 9 + names.index("robot0:FFJ3")] = -3.0
            params[:, 9 + names.index("robot0:MFJ3")] = 3.0
            params[:, 9 + names.index("robot0:RFJ3")] = -3.0
    if energy == "pose":
        with torch.no_grad():
            params[:, 9:15] = torch.tensor([6.0, -7.0, 5.5, 0.2, -5.0, 9.0])

    def f(p):
        state = hand.forward(p)
        if energy == "pen":
            return penetration_energy(hand, state, cloud)
        if energy == "spen":
            return self_penetration_energy(hand, state)
        return pose_energy(hand, state)

    value = f(params)
    assert bool((value > 0).all()), f"E_{energy} is inactive in the gradient check"
    assert torch.autograd.gradcheck(f, (params,), eps=1e-7, atol=1e-5, rtol=1e-4)


def test_query_point_gradients_match_finite_differences():
    hand = HandModel(HandConfig(n_query_points=20), dtype=torch.float64)
    params = _gradcheck_params(hand, np.random.default_rng(4))
    assert torch.autograd.gradcheck(lambda p: hand.query_points(hand.forward(p)), (params,), eps=1e-7, atol=1e-6)

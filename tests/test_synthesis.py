"""Demo synthesis: the closure term rewards hands whose contacts oppose each other across the part."""

import numpy as np
import torch

from naf_bench.geometry import face_normals, sample_surface
from naf_bench.optim.synthesis import soft_normals


def _box_surface(n=4000, half=(0.03, 0.02, 0.05), seed=0):
    """Points and outward normals on a closed box (m)."""
    import trimesh

    mesh = trimesh.creation.box(extents=2 * np.asarray(half))
    points, face = sample_surface(mesh.vertices, mesh.faces, n, np.random.default_rng(seed))
    return points, face_normals(mesh.vertices, mesh.faces)[face]


def test_face_normals_point_out_of_a_closed_mesh():
    points, normals = _box_surface()
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert np.all((points * normals).sum(axis=1) > 0)  # the box is centred on the origin


def test_soft_normals_are_the_surface_normal_near_a_contact_and_unit_length():
    points, normals = _box_surface()
    pts, nrm = torch.as_tensor(points), torch.as_tensor(normals)
    contacts = torch.tensor([[[0.035, 0.0, 0.0], [0.0, -0.025, 0.01], [0.0, 0.0, 0.052]]], dtype=pts.dtype)
    got = soft_normals(contacts, pts, nrm, 0.005)[0]
    assert torch.allclose(got.norm(dim=-1), torch.ones(3, dtype=pts.dtype))
    want = torch.tensor([[1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]], dtype=pts.dtype)
    assert (got * want).sum(-1).min() > 0.99


def test_the_closure_term_is_small_for_an_opposed_pinch_and_large_for_a_one_sided_touch():
    points, normals = _box_surface()
    pts, nrm = torch.as_tensor(points), torch.as_tensor(normals)
    pinch = torch.tensor([[[0.032, 0.0, 0.0], [-0.032, 0.0, 0.0]]], dtype=pts.dtype)
    one_side = torch.tensor([[[0.032, 0.0, 0.0], [0.032, 0.01, 0.02]]], dtype=pts.dtype)
    closure = [soft_normals(c, pts, nrm, 0.005).sum(dim=1).norm(dim=-1).item() for c in (pinch, one_side)]
    assert closure[0] < 0.05 and closure[1] > 1.9

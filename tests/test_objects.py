"""The committed object library: watertight, fully labelled, covered by its convex pieces, real sizes and masses."""

from pathlib import Path

import manifold3d
import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

from naf_bench.objects.generator import CATEGORIES
from naf_bench.objects.library import ASSET_DIR, asset_bytes, asset_index, build_instance, labelled_mesh, load_object
from naf_bench.objects.parts import PART_NAMES, part_id

MIN_COVERAGE = 0.97
"""Least fraction of an object's volume inside the union of its convex pieces."""
HULL_VOLUME_RATIO = (0.97, 1.15)
"""Accepted range of (sum of the pieces' hull volumes) / (mesh volume): the pieces neither miss
much of the body nor bulge much beyond it (concave seams filled)."""

ENTRIES = sorted(asset_index().items())
IDS = [stem for stem, _ in ENTRIES]

EXPECTED_PARTS = {
    "monkey": {"head", "face", "ear", "back", "belly", "left_arm", "right_arm", "leg", "tail"},
    "horse": {"head", "ear", "neck", "back", "belly", "leg", "tail"},
    "giraffe": {"head", "ear", "horn", "neck", "back", "belly", "leg", "tail"},
    "rhino": {"head", "ear", "horn", "neck", "back", "belly", "leg", "tail"},
    "dinosaur": {"head", "neck", "back", "belly", "leg", "tail"},
    "nail_hammer": {"handle", "hammer_head", "claw"},
    "thor_hammer": {"handle", "hammer_head"},
    "rubber_mallet": {"handle", "hammer_head"},
}


def _covered_fraction(verts, faces, hulls) -> float:
    """Volume of mesh-and-pieces over mesh volume, by an exact manifold3d intersection."""
    solid = manifold3d.Manifold(manifold3d.Mesh(verts.astype(np.float32), faces.astype(np.uint32)))
    pieces = manifold3d.Manifold.batch_boolean([manifold3d.Manifold.hull_points(h) for h in hulls], manifold3d.OpType.Add)
    return (solid ^ pieces).volume() / solid.volume()


@pytest.mark.parametrize("stem, entry", ENTRIES, ids=IDS)
def test_object_is_watertight_fully_labelled_and_covered(stem, entry):
    model = load_object(entry["category"], entry["instance"])
    verts, faces, ids = labelled_mesh(model)
    mesh = trimesh.Trimesh(verts, faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert len(ids) == len(faces) and np.all(ids > 0) and np.all(ids < len(PART_NAMES))  # every face has a real part
    assert abs(mesh.volume - entry["stats"]["volume_m3"]) < 1e-3 * entry["stats"]["volume_m3"]
    assert 1 <= len(model.collision) <= 20
    hull_volume = sum(ConvexHull(h).volume for h in model.collision)
    assert HULL_VOLUME_RATIO[0] <= hull_volume / mesh.volume <= HULL_VOLUME_RATIO[1]
    assert _covered_fraction(verts, faces, model.collision) >= MIN_COVERAGE
    assert abs(verts[:, 2].min()) < 1e-6  # stands on z = 0


@pytest.mark.parametrize("stem, entry", ENTRIES, ids=IDS)
def test_object_has_real_size_mass_and_its_category_parts(stem, entry):
    model = load_object(entry["category"], entry["instance"])
    kind = CATEGORIES.get(model.category).kind
    longest = float(np.ptp(model.vertices, axis=0).max())
    low, high = {"animal": (0.15, 0.30), "tool": (0.25, 0.35), "distractor": (0.04, 0.25)}[kind]
    assert low <= longest <= high + 1e-6
    mass_range = {"animal": (0.10, 0.30), "tool": (0.20, 0.50), "distractor": (0.03, 0.40)}[kind]
    assert mass_range[0] <= model.mass_kg <= mass_range[1]
    expected = EXPECTED_PARTS.get(model.category, {"body"})
    assert set(model.part_labels) == expected
    assert all(len(p.faces) >= 4 for p in model.parts)


def _part_normal(model, label) -> np.ndarray:
    verts, faces, ids = labelled_mesh(model)
    tri = verts[faces[ids == part_id(label)]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).sum(axis=0)  # area-weighted
    return n / np.linalg.norm(n)


@pytest.mark.parametrize("category", ["horse", "giraffe", "rhino", "dinosaur"])
def test_back_means_the_top_of_every_quadruped(category):
    model = load_object(category)
    assert _part_normal(model, "back")[2] > 0.6
    assert _part_normal(model, "belly")[2] < -0.6


def test_monkey_back_faces_minus_x_and_its_right_arm_is_on_minus_y():
    model = load_object("monkey")
    assert _part_normal(model, "back")[0] < -0.6
    arm = {p.label: p.vertices for p in model.parts}
    assert arm["right_arm"][:, 1].mean() < -0.04 < 0.04 < arm["left_arm"][:, 1].mean()
    assert arm["face"][:, 0].mean() > 0.02  # it looks towards +x


def test_giraffe_has_a_long_neck_and_long_legs():
    giraffe, horse = load_object("giraffe"), load_object("horse")
    neck = {p.label: p.vertices for p in giraffe.parts}["neck"]
    horse_neck = {p.label: p.vertices for p in horse.parts}["neck"]
    assert np.ptp(neck[:, 2]) > 0.11 and np.ptp(neck[:, 2]) > 1.4 * np.ptp(horse_neck[:, 2])
    legs = {p.label: p.vertices for p in giraffe.parts}["leg"]
    assert legs[:, 2].max() > 0.12  # legs reach above 12 cm
    assert giraffe.vertices[:, 2].max() > 0.27  # the tallest toy


def test_rhino_is_stocky_with_a_horn():
    rhino, horse = load_object("rhino"), load_object("horse")
    size = np.ptp(rhino.vertices, axis=0)
    assert size[2] < 0.6 * size[0] and size[1] > np.ptp(horse.vertices, axis=0)[1]
    horn = {p.label: p.vertices for p in rhino.parts}["horn"]
    assert horn[:, 0].max() > rhino.vertices[:, 0].max() - 0.03  # at the front


def test_hammers_have_the_handle_towards_minus_x_and_the_head_at_plus_x():
    for name in ("nail_hammer", "thor_hammer", "rubber_mallet"):
        parts = {p.label: p.vertices for p in load_object(name).parts}
        assert parts["handle"][:, 0].mean() < parts["hammer_head"][:, 0].mean()
        assert np.ptp(parts["handle"][:, 0]) > 0.15
    thor = {p.label: p.vertices for p in load_object("thor_hammer").parts}
    nail = {p.label: p.vertices for p in load_object("nail_hammer").parts}
    assert np.ptp(thor["hammer_head"], axis=0).prod() > 5 * np.ptp(nail["hammer_head"], axis=0).prod()  # a big block
    assert np.ptp(thor["handle"][:, 0]) < np.ptp(nail["handle"][:, 0])  # short and thick
    assert np.ptp(thor["handle"][:, 1]) > np.ptp(nail["handle"][:, 1])


def test_instances_of_a_category_differ_in_shape_and_mass():
    a, b = load_object("monkey", 0), load_object("monkey", 1)
    assert a.mass_kg != b.mass_kg
    assert not np.allclose(np.ptp(a.vertices, axis=0), np.ptp(b.vertices, axis=0))
    assert set(a.part_labels) == set(b.part_labels)


def test_at_least_six_distractor_kinds():
    kinds = [c for c in CATEGORIES.names() if CATEGORIES.get(c).kind == "distractor"]
    assert len(kinds) >= 6


def test_index_matches_the_committed_files_and_assets_stay_small():
    total = 0
    for stem, entry in ENTRIES:
        import hashlib

        data = (ASSET_DIR / entry["file"]).read_bytes()
        assert hashlib.sha256(data).hexdigest() == entry["sha256"], stem
        total += len(data)
    assert {e["category"] for _, e in ENTRIES} == set(CATEGORIES.names())
    assert total < 20e6


@pytest.mark.parametrize("category", ["box", "cone", "rubber_mallet"])
def test_regenerating_gives_byte_identical_assets(category):
    committed = (ASSET_DIR / f"{category}_0.npz").read_bytes()
    assert asset_bytes(build_instance(category, 0), 0) == committed


@pytest.mark.slow
@pytest.mark.parametrize("stem, entry", ENTRIES, ids=IDS)
def test_regenerating_every_asset_is_byte_identical(stem, entry):
    committed = (ASSET_DIR / entry["file"]).read_bytes()
    assert asset_bytes(build_instance(entry["category"], entry["instance"]), entry["instance"]) == committed


def test_unknown_category_and_instance_are_clear_errors():
    from naf_bench.errors import NafBenchError

    with pytest.raises(NafBenchError, match="unknown object category 'unicorn'.*monkey"):
        load_object("unicorn")
    with pytest.raises(NafBenchError, match="horse has no instance 99"):
        load_object("horse", 99)
    with pytest.raises(NafBenchError, match="contain no '/'"):
        load_object("horse", 0, name="a/b")


def test_gallery_is_committed():
    path = Path(__file__).resolve().parents[1] / "results" / "figures" / "objects.png"
    assert path.exists() and path.stat().st_size > 50_000

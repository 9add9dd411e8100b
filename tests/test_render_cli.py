"""The render command as a user runs it, determinism, and bad input."""

import hashlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from naf_bench.cli import main
from naf_bench.sensing.pointcloud import read_ply


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("render")
    for name, seed in [("a", 3), ("b", 3), ("c", 4)]:
        assert main(["render", "--task", "primitives", "--seed", str(seed), "--out", str(out / name)]) == 0
    return out


def test_render_writes_every_documented_file(rendered):
    names = {p.name for p in (rendered / "a").iterdir()}
    for i in range(4):
        assert {f"cam{i}_rgb.png", f"cam{i}_depth.png", f"cam{i}_seg.png"} <= names
    assert {"cameras.json", "cloud.ply", "cloud.png"} <= names
    depth = np.asarray(Image.open(rendered / "a" / "cam0_depth.png"))
    assert depth.dtype == np.uint16 and 900 < np.median(depth[depth > 0]) < 2000  # millimetres
    cloud = read_ply(rendered / "a" / "cloud.ply")
    assert len(cloud) > 1000 and set(np.unique(cloud.object_ids)) <= {1, 2, 3}


def test_same_seed_gives_byte_identical_images_and_clouds(rendered):
    assert _digest(rendered / "a") == _digest(rendered / "b")


def test_different_seed_gives_a_different_scene(rendered):
    a, c = _digest(rendered / "a"), _digest(rendered / "c")
    assert a["cloud.ply"] != c["cloud.ply"] and a["cam0_rgb.png"] != c["cam0_rgb.png"]


def test_unknown_task_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["render", "--task", "no_such_task", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "unknown task 'no_such_task'" in err and "primitives" in err
    assert not out.exists()


def test_unwritable_output_folder_exits_2(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("keep me")
    assert main(["render", "--task", "primitives", "--out", str(blocker / "sub")]) == 2
    assert "cannot create output folder" in capsys.readouterr().err
    assert main(["render", "--task", "primitives", "--out", str(blocker)]) == 2
    assert blocker.read_text() == "keep me"


def test_bad_override_exits_2(tmp_path, capsys):
    assert main(["render", "--task", "primitives", "--out", str(tmp_path / "x"), "--set", "camera.zoom=2"]) == 2
    assert "unknown config key" in capsys.readouterr().err


def test_list_and_help(capsys):
    assert main(["list"]) == 0
    assert "primitives" in capsys.readouterr().out
    assert main(["--help"]) == 0

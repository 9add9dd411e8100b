"""Write a world as a standalone MJCF folder that MuJoCo and its viewer open without naf-bench.

A world's :class:`mujoco.MjSpec` holds the generated objects' meshes inline
(vertices and faces), but the Shadow Hand's meshes are files of the installed
gymnasium-robotics package, named relative to that package's folder. The
export copies every referenced mesh file into ``OUT/meshes/``, points the
compiler's ``meshdir`` there and writes ``OUT/scene.xml``, so the folder can be
moved, opened with ``python -m mujoco.viewer --mjcf OUT/scene.xml`` or loaded
with :func:`mujoco.MjModel.from_xml_path`. The licence notice that the mesh files'
package keeps with them (the nearest ``LICENSE.md`` above a mesh file) is copied
beside them, as that notice asks.

The complete robot (UR10e arm and Shadow Hand, both wrist joints free: 30 hinges)
is committed as :data:`COMMITTED_ROBOT`, written by
``naf-bench export --robot-only --free-wrist --out assets/shadow_ur10e``;
``tests/test_export.py`` checks that it still matches what that command builds.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Iterable

import mujoco

from naf_bench.errors import NafBenchError
from naf_bench.io import atomic_write_bytes
from naf_bench.paths import ASSETS_DIR

MESH_FOLDER = "meshes"
"""Sub-folder of the export that holds the copied mesh files."""

LICENCE_NAME = "LICENSE.md"
"""Name of the licence notice looked for above each mesh file and copied into the mesh folder."""

LICENCE_LEVELS = 3
"""How many folders above a mesh file's own folder are searched for its licence notice."""

COMMITTED_ROBOT = ASSETS_DIR / "shadow_ur10e" / "robot.xml"
"""The complete robot, arm and hand with free wrist, as one MJCF (its meshes in ``meshes/`` beside it)."""


def _licence_of(mesh_file: Path) -> Path | None:
    """The nearest licence notice in the mesh file's folder or up to :data:`LICENCE_LEVELS` folders above it."""
    for folder in list(mesh_file.resolve().parents)[:LICENCE_LEVELS + 1]:
        if (folder / LICENCE_NAME).is_file():
            return folder / LICENCE_NAME
    return None


def _find(name: str, search: list[Path]) -> Path:
    """The first file called ``name`` (a path relative to some folder of ``search``, or absolute)."""
    candidate = Path(name)
    if candidate.is_absolute() and candidate.is_file():
        return candidate
    for folder in search:
        if (folder / name).is_file():
            return folder / name
    raise NafBenchError(f"mesh file {name!r} not found in {', '.join(map(str, search)) or 'any folder'}")


def export_spec(spec: mujoco.MjSpec, out: Path, mesh_folders: Iterable[Path] = (), name: str = "scene.xml",
                keyframe_qpos=None) -> Path:
    """Write ``spec`` as ``out/name`` with its mesh files copied to ``out/meshes``; the path of the MJCF.

    ``mesh_folders``: where file-backed meshes may live (besides the spec's own ``meshdir``).
    ``keyframe_qpos`` (nq,), when given, is stored as a keyframe called ``exported`` (e.g. the executed grasp).
    The spec is changed in place (its ``meshdir`` and file names), so pass one built for the export.
    """
    out = Path(out)
    search = [Path(spec.meshdir)] if spec.meshdir else []
    search += [Path(f) for f in mesh_folders]
    copied: dict[str, str] = {}
    for mesh in spec.meshes:
        if not mesh.file:
            continue
        source = _find(mesh.file, search)
        target = copied.setdefault(str(source), source.name)
        if list(copied.values()).count(target) > 1:
            raise NafBenchError(f"two different mesh files are both called {target!r}; cannot flatten them into {MESH_FOLDER}/")
        (out / MESH_FOLDER).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, out / MESH_FOLDER / target)
        mesh.file = target
    # one notice per distinct licence file, in a fixed order: LICENSE.md, then LICENSE-2.md, ...
    licences = sorted({str(lic) for lic in map(_licence_of, map(Path, copied)) if lic is not None})
    for i, licence in enumerate(licences):
        shutil.copyfile(licence, out / MESH_FOLDER / (LICENCE_NAME if i == 0 else f"LICENSE-{i + 1}.md"))
    spec.meshdir = MESH_FOLDER
    if keyframe_qpos is not None:
        spec.add_key(name="exported", qpos=list(map(float, keyframe_qpos)))
    path = out / name
    atomic_write_bytes(path, spec.to_xml().encode())
    return path

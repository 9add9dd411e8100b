"""One source of defaults: frozen dataclasses, one a stage.

Every field carries a one-line docstring with its unit; ``naf-bench config``
prints them and ``--set section.field=value`` overrides them on any command.
Stages that own a config define it beside their code and it is gathered here
into :class:`BenchConfig`.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import textwrap
import typing
from dataclasses import dataclass, field
from functools import lru_cache

from naf_bench.coerce import Source, coerce
from naf_bench.errors import NafBenchError
from naf_bench.features.config import FeatureConfig
from naf_bench.fields.config import FieldsConfig
from naf_bench.hand.config import HandConfig
from naf_bench.optim.config import OptimConfig, SynthesisConfig
from naf_bench.lift.config import LiftConfig
from naf_bench.robot.config import RobotConfig


@dataclass(frozen=True)
class WorldConfig:
    """The tabletop world and its physics."""

    table_size_m: float = 1.0
    """Edge length of the square table top (m); the world origin is its centre, z up."""
    table_thickness_m: float = 0.04
    """Thickness of the table slab (m)."""
    timestep_s: float = 0.002
    """Physics timestep (s)."""
    settle_time_s: float = 1.5
    """Simulated time objects are left to fall and settle before sensing (s)."""
    noslip_iterations: int = 5
    """MuJoCo noslip solver iterations (stops slow slip under pinch grasps)."""
    object_friction: float = 0.9
    """Sliding friction of objects, table and box (dimensionless)."""


@dataclass(frozen=True)
class CameraConfig:
    """Four RGBD cameras at the table corners, modelled on the Femto Bolt (NFOV unbinned)."""

    width_px: int = 640
    """Image width (pixels)."""
    height_px: int = 576
    """Image height (pixels)."""
    hfov_deg: float = 75.0
    """Horizontal field of view (degrees)."""
    vfov_deg: float = 65.0
    """Vertical field of view (degrees)."""
    height_m: float = 1.0
    """Height of each camera above the table top (m)."""
    corner_offset_m: float = 0.5
    """Distance of each camera from the table centre along x and along y (m): the corners."""
    near_m: float = 0.05
    """Near clipping plane (m)."""
    max_depth_m: float = 3.0
    """Depth beyond this is reported invalid (m)."""


@dataclass(frozen=True)
class DepthNoiseConfig:
    """Depth-noise model: axial noise growing with depth, dropouts at depth edges, quantisation."""

    enabled: bool = True
    """Apply the noise model (false gives the renderer's exact depth)."""
    sigma_base_m: float = 0.0008
    """Axial noise standard deviation at the reference depth (m)."""
    sigma_quadratic: float = 0.0012
    """Growth of the noise standard deviation with (depth - 0.4 m)^2 (1/m)."""
    edge_jump_m: float = 0.02
    """A pixel whose depth differs from a neighbour's by more than this is invalid (m)."""
    quantisation_m: float = 0.001
    """Depth quantisation step (m); the Femto Bolt reports millimetres."""


@dataclass(frozen=True)
class CloudConfig:
    """Fused point cloud: workspace crop, table-plane removal, downsampling."""

    workspace_half_extent_m: float = 0.45
    """Half edge of the square workspace crop around the table centre (m)."""
    workspace_z_min_m: float = -0.03
    """Lowest height kept by the crop (m)."""
    workspace_z_max_m: float = 0.6
    """Highest height kept by the crop (m)."""
    ransac_threshold_m: float = 0.006
    """Distance to the fitted table plane under which a point is table (m)."""
    ransac_iterations: int = 200
    """RANSAC plane hypotheses tried."""
    voxel_size_m: float = 0.004
    """Voxel edge for downsampling; 0 keeps every point (m)."""
    outlier_radius_m: float = 0.012
    """Radius of the isolated-point filter run after downsampling (m)."""
    outlier_min_neighbours: int = 4
    """Points with fewer neighbours than this within the radius are dropped (noise, stray table pixels)."""


@dataclass(frozen=True)
class BenchConfig:
    """Every stage's settings."""

    world: WorldConfig = field(default_factory=WorldConfig)
    """The tabletop world and its physics."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """The four RGBD cameras."""
    noise: DepthNoiseConfig = field(default_factory=DepthNoiseConfig)
    """The depth-noise model."""
    cloud: CloudConfig = field(default_factory=CloudConfig)
    """Point-cloud processing."""
    features: FeatureConfig = field(default_factory=FeatureConfig)
    """Backbones and per-point features."""
    fields: FieldsConfig = field(default_factory=FieldsConfig)
    """Feature fields (DFF, SparseDFF, NAF) and their pre-training cache."""
    robot: RobotConfig = field(default_factory=RobotConfig)
    """The UR10e + Shadow Hand: placement, gains, wrist lock, arm IK."""
    hand: HandConfig = field(default_factory=HandConfig)
    """The torch hand model: query points, self-penetration keypoints, pose energy."""
    lift: LiftConfig = field(default_factory=LiftConfig)
    """The lift-test protocol and its success thresholds."""
    optim: OptimConfig = field(default_factory=OptimConfig)
    """Grasp-transfer optimisation (paper Eq. 6-7)."""
    synthesis: SynthesisConfig = field(default_factory=SynthesisConfig)
    """Demo-grasp synthesis against the object's geometry."""


@lru_cache(maxsize=None)
def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass, by field name."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, nxt in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            if isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str):
                docs[node.target.id] = nxt.value.value.strip()
    return docs


def describe(cfg: object, prefix: str = "") -> list[tuple[str, object, str]]:
    """Flatten a config into (dotted key, value, docstring) rows."""
    rows: list[tuple[str, object, str]] = []
    docs = field_docs(type(cfg))
    for f in dataclasses.fields(cfg):  # type: ignore[arg-type]
        value = getattr(cfg, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            rows.extend(describe(value, key + "."))
        else:
            rows.append((key, value, docs.get(f.name, "")))
    return rows


COMMAND_LINE = Source(lambda key: f"--set {key}", text=True)
"""``--set section.field=value`` text; errors read "--set optim.steps: expected an integer, got 'x'"."""


def apply_overrides(cfg, overrides: typing.Iterable[str]):
    """Return a copy of ``cfg`` with ``section.field=value`` overrides applied.

    Unknown keys and unparsable values raise :class:`NafBenchError` naming the
    valid keys.
    """
    for item in overrides:
        if "=" not in item:
            raise NafBenchError(f"--set expects section.field=value, got {item!r}")
        key, text = item.split("=", 1)
        cfg = _replace_path(cfg, key.strip().split("."), text, key.strip())
    return cfg


def _replace_path(obj, path: list[str], text: str, key: str):
    names = {f.name: f for f in dataclasses.fields(obj)}
    if path[0] not in names:
        valid = ", ".join(k for k, _, _ in describe(obj))
        raise NafBenchError(f"unknown config key {key!r}; valid keys: {valid}")
    current = getattr(obj, path[0])
    if len(path) == 1:
        if dataclasses.is_dataclass(current):
            raise NafBenchError(f"config key {key!r} is a section; set one of its fields")
        hints = typing.get_type_hints(type(obj))
        new = coerce(text, hints[path[0]], key, COMMAND_LINE)
    else:
        if not dataclasses.is_dataclass(current):
            raise NafBenchError(f"unknown config key {key!r}")
        new = _replace_path(current, path[1:], text, key)
    return dataclasses.replace(obj, **{path[0]: new})

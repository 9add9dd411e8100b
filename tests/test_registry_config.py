import dataclasses

import pytest

from naf_bench.config import BenchConfig, apply_overrides, describe, field_docs
from naf_bench.errors import NafBenchError, UnknownNameError
from naf_bench.registry import Registry


def test_registry_rejects_duplicates_and_lists_valid_names():
    reg: Registry[int] = Registry("widget")

    @reg.register("a")
    def _a():
        return 1

    reg.add("b", 2)
    with pytest.raises(ValueError, match="already registered"):
        reg.add("a", 3)
    with pytest.raises(UnknownNameError, match="valid widgets: a, b"):
        reg.get("zzz")
    assert reg.names() == ["a", "b"] and "a" in reg and len(reg) == 2


def _sections(cfg):
    return [f.name for f in dataclasses.fields(cfg)]


@pytest.mark.parametrize("section", _sections(BenchConfig()))
def test_every_config_field_is_documented(section):
    sub = getattr(BenchConfig(), section)
    docs = field_docs(type(sub))
    missing = [f.name for f in dataclasses.fields(sub) if not docs.get(f.name) and not dataclasses.is_dataclass(getattr(sub, f.name))]
    assert not missing, f"{section}: fields without a docstring: {missing}"
    assert type(sub).__dataclass_params__.frozen


def test_overrides_apply_and_coerce_types():
    cfg = apply_overrides(BenchConfig(), ["noise.enabled=false", "camera.width_px=320", "world.timestep_s=0.004"])
    assert cfg.noise.enabled is False and cfg.camera.width_px == 320 and cfg.world.timestep_s == 0.004
    assert BenchConfig().noise.enabled is True  # the defaults are untouched


@pytest.mark.parametrize(
    "override, message",
    [
        ("noise.bogus=1", "unknown config key 'noise.bogus'"),
        ("camera.width_px=wide", "not a valid int"),
        ("noise.enabled=maybe", "not a boolean"),
        ("noise", "section.field=value"),
        ("camera=3", "is a section"),
    ],
    ids=["unknown-key", "bad-int", "bad-bool", "no-equals", "section"],
)
def test_bad_overrides_name_the_problem(override, message):
    with pytest.raises(NafBenchError, match=message):
        apply_overrides(BenchConfig(), [override])


def test_describe_lists_every_leaf_with_its_doc():
    rows = describe(BenchConfig())
    keys = [k for k, _, _ in rows]
    assert "camera.width_px" in keys and "cloud.voxel_size_m" in keys
    assert all(doc for _, _, doc in rows)

import dataclasses

import pytest
import torch

from naf_bench.cli import main
from naf_bench.coerce import Source, coerce, read_section
from naf_bench.config import BenchConfig, apply_overrides, describe, field_docs
from naf_bench.errors import NafBenchError, UnknownNameError
from naf_bench.eval.experiments import SceneRef
from naf_bench.features.backbones import BACKBONES
from naf_bench.fields.base import FieldKind, Pretrained, cache_folder
from naf_bench.fields.config import FieldsConfig
from naf_bench.fields.registry import FIELDS
from naf_bench.methods import METHODS
from naf_bench.objects.generator import CATEGORIES, category
from naf_bench.registry import Registry
from naf_bench.scene.tasks import TASKS

# -- registries ------------------------------------------------------------------------------------

REGISTRIES = {"FIELDS": FIELDS, "BACKBONES": BACKBONES, "METHODS": METHODS, "CATEGORIES": CATEGORIES, "TASKS": TASKS}
ENTRIES = [(label, name) for label, reg in REGISTRIES.items() for name in reg.names()]
ENTRY_IDS = [f"{label}:{name}" for label, name in ENTRIES]


@dataclasses.dataclass(frozen=True)
class Widget:
    name: str


def test_registry_rejects_duplicates_and_lists_valid_names():
    reg: Registry[Widget] = Registry("widget")
    a = reg.register(Widget("a"))
    reg.register(Widget("b"))
    with pytest.raises(ValueError, match="'a' is already registered"):
        reg.register(Widget("a"))
    with pytest.raises(UnknownNameError, match="valid widgets: a, b"):
        reg.get("zzz")
    assert reg.get("a") is a and reg.names() == ["a", "b"] and "a" in reg and len(reg) == 2


def test_the_bare_decorator_registers_a_class_under_its_own_name():
    reg: Registry[type] = Registry("widget")

    @reg.register
    class Mine:
        name = "mine"

    assert reg.get("mine") is Mine
    with pytest.raises(TypeError, match="no name to register under"):
        reg.register(Widget(""))


def test_field_kinds_register_one_instance_under_their_name():
    reg = type(FIELDS)("field")

    @reg.register
    class Tiny(FieldKind):
        name = "tiny"

    assert isinstance(reg.get("tiny"), Tiny)


@pytest.mark.parametrize("label, name", ENTRIES, ids=ENTRY_IDS)
def test_every_entry_is_registered_under_its_own_name(label, name):
    assert REGISTRIES[label].get(name).name == name


@pytest.mark.parametrize("label, name", ENTRIES, ids=ENTRY_IDS)
def test_registering_an_entry_again_raises(label, name):
    reg = REGISTRIES[label]
    entry = reg.get(name)
    again = type(entry) if label == "FIELDS" else entry  # FIELDS is decorated with the class and holds an instance
    with pytest.raises(ValueError, match=f"{name!r} is already registered"):
        reg.register(again)
    assert reg.get(name) is entry


def test_a_category_is_named_after_its_generator():
    @category(kind="animal", instances=1)
    def unicorn_for_this_test(v):
        raise AssertionError("never built")

    try:
        assert CATEGORIES.get("unicorn_for_this_test").name == "unicorn_for_this_test"
        with pytest.raises(ValueError, match="already registered"):
            category(kind="animal", instances=1)(unicorn_for_this_test)
    finally:
        CATEGORIES._entries.pop("unicorn_for_this_test", None)  # keep the registry as the package defines it


def test_list_shows_every_registered_backbone_and_method(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in BACKBONES.names() + METHODS.names():
        assert f"  {name} " in out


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
        ("camera.width_px=wide", "--set camera.width_px: expected an integer, got 'wide'"),
        ("noise.enabled=maybe", "--set noise.enabled: expected a boolean"),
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


def test_overrides_set_optional_fields():
    assert apply_overrides(BenchConfig(), ["fields.cache_dir=/tmp/nb"]).fields.cache_dir == "/tmp/nb"
    assert apply_overrides(BenchConfig(), ["fields.cache_dir="]).fields.cache_dir == ""


# -- one coercion for --set, task files and the experiments file -----------------------------------

TOML = Source(lambda field: f"f.toml: field {field!r}")
TEXT = Source(lambda field: f"--set {field}", text=True)


@pytest.mark.parametrize(
    "value, kind, source, expected",
    [
        (3, float, TOML, 3.0),
        (True, bool, TOML, True),
        ("off", bool, TEXT, False),
        ("7", int, TEXT, 7),
        ("0.5", float, TEXT, 0.5),
        ([1, 2], tuple[int, ...], TOML, (1, 2)),
        ("1, 2", tuple[int, int], TEXT, (1, 2)),
        (None, str | None, TOML, None),
        ("none", int | None, TEXT, None),
        ("none", str | None, TEXT, "none"),
        ({"naf": 3}, dict[str, int], TOML, {"naf": 3}),
        ("monkey:3", SceneRef, TOML, SceneRef("monkey", 3)),
    ],
    ids=["int-as-float", "bool", "text-bool", "text-int", "text-float", "tuple", "text-pair", "none", "text-none",
         "text-none-string", "table", "from-text"],
)
def test_coerce_converts_to_the_annotated_type(value, kind, source, expected):
    assert coerce(value, kind, "x", source) == expected


@pytest.mark.parametrize(
    "value, kind, source, message",
    [
        (True, int, TOML, "f.toml: field 'x': expected an integer, got True"),
        ("3", int, TOML, "f.toml: field 'x': expected an integer, got '3'"),
        (float("nan"), float, TOML, "f.toml: field 'x': expected a number, got nan"),
        ("inf", float, TEXT, "--set x: expected a number, got 'inf'"),
        ("maybe", bool, TEXT, "--set x: expected a boolean (true or false), got 'maybe'"),
        ([1, "a"], tuple[int, ...], TOML, "f.toml: field 'x[1]': expected an integer, got 'a'"),
        ([1], tuple[int, int], TOML, "f.toml: field 'x': expected 2 values, got 1"),
        ({"naf": "ten"}, dict[str, int], TOML, "f.toml: field 'x.naf': expected an integer, got 'ten'"),
        ("monkey", SceneRef, TOML, "f.toml: field 'x': scene 'monkey' is not of the form task:seed"),
    ],
    ids=["bool-for-int", "string-for-int", "nan", "text-inf", "text-bool", "tuple-item", "pair-length", "table-value",
         "from-text"],
)
def test_coerce_names_the_source_and_the_field(value, kind, source, message):
    with pytest.raises(NafBenchError) as info:
        coerce(value, kind, "x", source)
    assert str(info.value) == message


@dataclasses.dataclass(frozen=True)
class Section:
    count: int
    ratio: float = 0.5


def test_read_section_rejects_unknown_and_missing_fields():
    assert read_section(Section, {"count": 2}, "s", TOML) == Section(2)
    with pytest.raises(NafBenchError, match=r"field 's.size': unknown field; allowed: count, ratio"):
        read_section(Section, {"count": 2, "size": 1}, "s", TOML)
    with pytest.raises(NafBenchError, match=r"field 's.count': missing \(required\)"):
        read_section(Section, {}, "s", TOML)
    with pytest.raises(NafBenchError, match=r"field 's': expected a table, got 3"):
        read_section(Section, 3, "s", TOML)


def test_the_three_readers_report_a_bad_integer_alike(tmp_path):
    """--set, a task file and the experiments file share one routine: the same problem text after their own prefix."""
    from naf_bench.eval.experiments import parse_experiments
    from naf_bench.scene.taskfile import load_task_file

    problem = "expected an integer, got 'wide'"
    with pytest.raises(NafBenchError) as cli:
        apply_overrides(BenchConfig(), ["camera.width_px=wide"])
    task = tmp_path / "t.toml"
    task.write_text('description = "d"\nlayout = "single"\n[target]\ncategory = "horse"\ninstances = ["wide"]\n'
                    '[success]\ntarget_parts = ["back"]\n')
    with pytest.raises(NafBenchError) as taskfile:
        load_task_file(task)
    row = {"name": "r", "table": "scene", "pretrain": ["monkey:1"], "demo": "d", "test": "t", "seeds": ["wide"], "paper": {}}
    ablation = {"demo": "d", "evaluate": "t", "seeds": [0], "pretrain_pool": ["monkey:1"], "scene_counts": [1]}
    with pytest.raises(NafBenchError) as experiments:
        parse_experiments({"row": [row], "ablation": ablation}, "exp.toml")
    assert str(cli.value) == f"--set camera.width_px: {problem}"
    assert str(taskfile.value) == f"task file {task}: field 'target.instances[0]': {problem}"
    assert str(experiments.value) == f"exp.toml: row 'r': field 'seeds[0]': {problem}"


# -- the pre-training cache folder ------------------------------------------------------------------


@pytest.fixture
def no_cache_env(monkeypatch, tmp_path):
    monkeypatch.delenv("NAF_BENCH_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    return monkeypatch


def test_the_default_cache_folder_is_per_user_not_the_working_directory(no_cache_env, tmp_path):
    assert FieldsConfig().cache_dir is None
    assert cache_folder(None) == tmp_path / "home" / ".cache" / "naf-bench"
    no_cache_env.setenv("XDG_CACHE_HOME", "relative/cache")  # not absolute: ignored, as the XDG spec asks
    assert cache_folder(None) == tmp_path / "home" / ".cache" / "naf-bench"
    no_cache_env.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_folder(None) == tmp_path / "xdg" / "naf-bench"
    no_cache_env.setenv("NAF_BENCH_CACHE_DIR", str(tmp_path / "own"))
    assert cache_folder(None) == tmp_path / "own"
    assert cache_folder(str(tmp_path / "explicit")) == tmp_path / "explicit"  # an explicit setting wins
    assert cache_folder("") is None  # empty: no caching


class _Constant(torch.nn.Module):
    def constructor_args(self) -> dict:
        return {}


class _TinyKind(FieldKind):
    """A kind whose pre-training is instant, to see where load_or_pretrain writes."""

    name = "tiny"
    needs_pretraining = True

    def pretrain(self, scenes, cfg, generator, device="cpu"):
        return Pretrained(self.name, _Constant())

    def model_from(self, constructor):
        return _Constant()

    def training_arrays(self, scene):
        return [torch.zeros(3).numpy()]


def test_pretraining_is_cached_in_the_resolved_folder(no_cache_env, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    no_cache_env.setenv("NAF_BENCH_CACHE_DIR", str(tmp_path / "own"))
    first = _TinyKind().load_or_pretrain([object()], FieldsConfig(), seed=0)
    assert first.cache_path is not None and first.cache_path.parent == tmp_path / "own"
    assert _TinyKind().load_or_pretrain([object()], FieldsConfig(), seed=0).from_cache
    assert not (tmp_path / "cache").exists()
    assert _TinyKind().load_or_pretrain([object()], FieldsConfig(cache_dir=""), seed=0).cache_path is None

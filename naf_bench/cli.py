"""The ``naf-bench`` command line. The only module that reads argv or exits.

Defaults come from the dataclasses in :mod:`naf_bench.config` (what a trial
computes; any field can be overridden with ``--set section.field=value``,
``naf-bench config`` lists them) and :class:`naf_bench.eval.options.RunOptions`
(how trials run: the options shared by run, tables and ablate, built from that
dataclass by :func:`naf_bench.cli_options.run_options`). Bad input exits with status 2 and a message
naming what is allowed.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import List, Optional

import typer

from naf_bench.errors import NafBenchError
from naf_bench.cli_options import run_options
from naf_bench.eval.options import RunOptions

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="naf-bench: one-shot dexterous grasp transfer (NAF, SparseDFF, DFF) as MuJoCo lift tests.",
)

SetOption = typer.Option(None, "--set", help="Override a config field: section.field=value (see `naf-bench config`).")

def _config(overrides: Optional[List[str]]):
    return RunOptions(overrides=tuple(overrides or ())).config()


def _echo_table(title: str, rows: list[tuple[str, str]]) -> None:
    typer.echo(f"{title}:")
    width = max((len(a) for a, _ in rows), default=0)
    for name, doc in rows:
        typer.echo(f"  {name.ljust(width)}  {doc}")


@app.command("list")
def list_cmd() -> None:
    """List the registered tasks, backbones and methods, and the experiment rows and demos."""
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.features.backbones import BACKBONES
    from naf_bench.methods import METHODS
    from naf_bench.scene.tasks import TASKS

    for title, registry in (("tasks", TASKS), ("backbones", BACKBONES), ("methods", METHODS)):
        _echo_table(title, [(n, registry.get(n).description) for n in registry])
    exp = load_experiments()
    _echo_table("experiment rows", [(r.name, f"{r.table} table; demo {r.demo}; pre-train {', '.join(map(str, r.pretrain))}") for r in exp.rows])
    _echo_table("demos", [(d.name, f"{d.task} seed {d.seed}, parts {', '.join(d.target_parts)}") for d in exp.demos])


@app.command("config")
def config_cmd(set_: Optional[List[str]] = SetOption) -> None:
    """Print every config field with its value and meaning."""
    from naf_bench.config import describe

    for key, value, doc in describe(_config(set_)):
        typer.echo(f"{key} = {value!r}  # {doc}")


@app.command("render")
def render_cmd(
    task: str = typer.Option(..., "--task", help="Task name (see `naf-bench list`)."),
    seed: int = typer.Option(0, "--seed", help="Scene seed (placement, depth noise, RANSAC)."),
    out: Path = typer.Option(..., "--out", help="Output folder (created if missing)."),
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Settle a task's scene, render the four RGBD cameras and write images, the fused cloud and a preview."""
    from naf_bench.io import ensure_writable_dir
    from naf_bench.scene.tasks import TASKS

    cfg = _config(set_)
    task_obj = TASKS.get(task)  # validate everything before writing anything
    out_dir = ensure_writable_dir(out)
    from naf_bench.sensing.export import write_observation
    from naf_bench.sensing.observe import observe

    obs = observe(task_obj, seed, cfg)
    written = write_observation(obs, out_dir, title=f"{task} seed {seed}: {len(obs.cloud)} points")
    typer.echo(f"{task} seed {seed}: {len(obs.fused)} fused points, {len(obs.cloud)} after segmentation and downsampling")
    typer.echo(f"wrote {len(written)} files to {out_dir}")


@app.command("export")
def export_cmd(
    task: Optional[str] = typer.Option(None, "--task", help="Task whose settled scene (table, objects, robot, cameras) is written; leave out with --robot-only."),
    seed: int = typer.Option(0, "--seed", help="Scene seed."),
    robot_only: bool = typer.Option(False, "--robot-only", help="Write the UR10e with the Shadow Hand alone (robot.xml)."),
    free_wrist: bool = typer.Option(False, "--free-wrist", help="With --robot-only: keep the hand's two wrist joints (trials lock them)."),
    grasp: Optional[Path] = typer.Option(None, "--grasp", help="A trial record (JSON): export its test scene with the robot posed at its grasp as the keyframe 'exported'."),
    out: Path = typer.Option(..., "--out", help="Output folder (created if missing): scene.xml or robot.xml, and meshes/."),
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Write a settled scene, or the robot alone, as MJCF with its meshes: `python -m mujoco.viewer --mjcf OUT/scene.xml`."""
    import mujoco

    from naf_bench.hand.mjcf import gymnasium_assets_dir
    from naf_bench.io import ensure_writable_dir
    from naf_bench.robot.model import attach_robot, robot_attacher
    from naf_bench.scene.export import export_spec
    from naf_bench.scene.tasks import TASKS, scene_for
    from naf_bench.scene.world import build_spec

    cfg = _config(set_)
    if sum([robot_only, task is not None, grasp is not None]) != 1:
        raise NafBenchError("give one of --task NAME (a scene), --grasp RECORD (a trial's scene and grasp) or --robot-only")
    if free_wrist and not robot_only:
        raise NafBenchError("--free-wrist applies to --robot-only (a scene's robot is the trials' one, wrist locked)")
    keyframe = None
    if grasp is not None:
        from naf_bench.eval.records import read_record
        from naf_bench.lift.protocol import Grasp, LiftTest

        if not grasp.is_file():
            raise NafBenchError(f"--grasp {str(grasp)!r}: no such trial record")
        rec = read_record(grasp)
        try:
            task, seed, target, parts, pose = rec["test_task"], int(rec["seed"]), rec["target"], rec["target_parts"], rec["grasp"]
        except (KeyError, TypeError, ValueError) as exc:
            raise NafBenchError(f"--grasp {str(grasp)!r} is not a trial record with a grasp ({exc})") from None
        if pose is None:
            raise NafBenchError(f"--grasp {str(grasp)!r}: the trial has no grasp (its outcome: {rec.get('outcome')})")
        lift = LiftTest(scene_for(task, seed, cfg.world), target, parts, cfg)
        if not lift.pose_kinematically(Grasp.from_dict(pose)):
            raise NafBenchError(f"--grasp {str(grasp)!r}: the arm cannot reach that grasp")
        spec, keyframe, name = lift.world.spec, lift.world.data.qpos.copy(), "scene.xml"
    elif robot_only:
        spec = mujoco.MjSpec()
        spec.modelname = "shadow_ur10e"
        attach_robot(spec, cfg.robot, lock_wrist=not free_wrist)
        name = "robot.xml"
    else:
        TASKS.get(task)  # an unknown task lists the valid ones before anything is written
        spec = build_spec(scene_for(task, seed, cfg.world), cfg.world, cfg.camera, robot_attacher(cfg.robot))
        name = "scene.xml"
    path = export_spec(spec, ensure_writable_dir(out), [gymnasium_assets_dir() / "stls" / "hand"], name=name,
                       keyframe_qpos=keyframe)
    model = mujoco.MjModel.from_xml_path(str(path))  # the written file must load on its own
    typer.echo(f"wrote {path}: {model.nbody} bodies, {model.njnt} joints, {model.nmesh} meshes")


@app.command("make-assets")
def make_assets_cmd(
    only: Optional[List[str]] = typer.Option(None, "--only", help="Regenerate only this object category (repeatable)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Asset folder (default: the package's assets/objects)."),
) -> None:
    """Regenerate the object assets (union, part labels, CoACD pieces) deterministically; slow (minutes)."""
    from naf_bench.io import ensure_writable_dir
    from naf_bench.objects.library import ASSET_DIR, make_assets

    out_dir = ensure_writable_dir(out if out is not None else ASSET_DIR)
    written = make_assets(out_dir, only, log=typer.echo)
    typer.echo(f"wrote {len(written)} files to {out_dir}")


@app.command("gallery")
def gallery_cmd(out: Path = typer.Option(..., "--out", help="PNG file to write.")) -> None:
    """A picture of every committed object, each part in its vocabulary colour."""
    from naf_bench.io import atomic_write_bytes, ensure_writable_dir
    from naf_bench.objects.gallery import gallery_png
    from naf_bench.objects.generator import CATEGORIES
    from naf_bench.objects.library import instances_of, load_object

    ensure_writable_dir(out.parent)
    kinds = ("animal", "tool", "distractor")
    names = sorted(CATEGORIES.names(), key=lambda n: (kinds.index(CATEGORIES.get(n).kind), n))
    models = [load_object(n, k, name=f"{n}_{k}") for n in names for k in instances_of(n)]
    atomic_write_bytes(out, gallery_png(models, columns=6, title="naf-bench objects, every instance, parts in vocabulary colours"))
    typer.echo(f"wrote {out}")


@app.command("show")
def show_cmd(
    task: List[str] = typer.Option(..., "--task", help="Task name, or task:seed (repeat for several panels)."),
    seed: int = typer.Option(0, "--seed", help="Scene seed of panels without their own; a task repeated gets seed, seed+1, ..."),
    out: Path = typer.Option(..., "--out", help="PNG file to write."),
    title: str = typer.Option("", "--title", help="Picture title."),
    set_: Optional[List[str]] = SetOption,
) -> None:
    """A picture of settled scenes: RGB from the arm's side and parts coloured, one panel per --task."""
    from naf_bench.io import atomic_write_bytes, ensure_writable_dir
    from naf_bench.scene.pictures import settled_scenes_png
    from naf_bench.scene.tasks import TASKS

    cfg = _config(set_)
    refs, seen = [], {}
    for item in task:  # validate everything before writing anything
        name, sep, own = item.partition(":")
        if sep and not own.lstrip("-").isdigit():
            raise NafBenchError(f"--task {item!r}: expected NAME or NAME:SEED")
        refs.append((TASKS.get(name), int(own) if sep else seed + seen.get(name, 0)))
        seen[name] = seen.get(name, 0) + (0 if sep else 1)
    ensure_writable_dir(out.parent)
    atomic_write_bytes(out, settled_scenes_png(refs, cfg, title=title))
    typer.echo(f"wrote {out}")


@app.command("field")
@run_options("backbone", "threads", "overrides")
def field_cmd(
    task: str = typer.Option(..., "--task", help="Task name (see `naf-bench list`)."),
    method: str = typer.Option(..., "--method", help="Field kind (see `naf-bench list`): dff, sparsedff, naf, or a control (dff_sharp, naf_idw_residual)."),
    seed: int = typer.Option(0, "--seed", help="Scene seed."),
    pretrain_seeds: str = typer.Option("1000,1001,1002,1003", "--pretrain-seeds", help="Seeds of the same task that pre-train naf and sparsedff (comma separated)."),
    demo: Optional[str] = typer.Option(None, "--demo", help="Demo whose hand's energy is sliced (default: the first experiment row testing --task, else a demo made in --task; 'none' skips)."),
    out: Path = typer.Option(..., "--out", help="Output folder (created if missing)."),
    options: RunOptions = RunOptions(),
) -> None:
    """Draw a scene's feature field: the cloud coloured by the PCA of its features, and 2D slices of a demo hand's energy."""
    from naf_bench.eval.demos import field_demo
    from naf_bench.features.backbones import make_backbone
    from naf_bench.fields.registry import FIELDS
    from naf_bench.fields.show import write_field_pictures
    from naf_bench.io import ensure_writable_dir
    from naf_bench.scene.tasks import TASKS

    cfg = options.config()
    try:
        seeds = tuple(int(s) for s in pretrain_seeds.split(",") if s.strip())
    except ValueError:
        raise NafBenchError(f"--pretrain-seeds expects comma-separated integers, got {pretrain_seeds!r}") from None
    if FIELDS.get(method).needs_pretraining and not seeds:  # validate everything before the slow work
        raise NafBenchError(f"method {method!r} needs at least one --pretrain-seeds seed")
    task_obj = TASKS.get(task)
    demo_hand = field_demo(task, demo)
    backbone = make_backbone(cfg.features)  # missing weights are bad input: found before anything is written
    out_dir = ensure_writable_dir(out)
    written = write_field_pictures(task_obj, method, seed, cfg, backbone, out_dir, seeds, demo=demo_hand)
    if demo_hand is None and (demo or "").lower() != "none":
        typer.echo("no demo grasp for this task: energy slices skipped (pass --demo NAME)")
    typer.echo(f"wrote {len(written)} files to {out_dir}")


@app.command("make-demos")
def make_demos_cmd(
    only: Optional[List[str]] = typer.Option(None, "--only", help="Synthesise only this demo (repeatable); default: all."),
    out: Optional[Path] = typer.Option(None, "--out", help="Demo folder (default: tasks/demos, the committed demos)."),
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Synthesise the demo grasps by optimisation against the object geometry; of those that pass the lift test, keep
    the most robust to palm perturbations (`--set synthesis.robust_*` tunes the comparison). A demo's own synthesis
    settings in experiments/paper.toml (e.g. its palm-tilt limit) apply unless `--set` names the same field."""
    from naf_bench.eval.demos import DEMO_DIR, make_demos
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.io import ensure_writable_dir

    cfg = _config(set_)
    for name in only or []:  # validate before the slow work
        load_experiments().demo(name)
    folder = ensure_writable_dir(out if out is not None else DEMO_DIR)
    # a synthesis setting given with --set wins over a demo's own one in experiments/paper.toml
    keep = [item.split("=", 1)[0].strip().removeprefix("synthesis.") for item in set_ or []
            if item.strip().startswith("synthesis.")]
    found = make_demos(only, cfg, folder=folder, log=typer.echo, keep=keep)
    missing = [n for n, ok in found.items() if not ok]
    typer.echo(f"{len(found) - len(missing)} of {len(found)} demos passed the lift test" + (f"; failed: {', '.join(missing)}" if missing else ""))
    if missing:
        raise typer.Exit(1)


@app.command("lift")
def lift_cmd(
    demo: str = typer.Option(..., "--demo", help="Demo name (see experiments/paper.toml)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Scene seed (default: the demo's own)."),
    record: Optional[Path] = typer.Option(None, "--record", help="Write the executed trial as MCAP (Foxglove) and a PNG of the final grasp beside it."),
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Execute a stored demo grasp in its scene with the lift test and print the trial record as JSON."""
    from naf_bench.eval.demos import replay_demo
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.io import ensure_writable_dir, to_json

    cfg = _config(set_)
    load_experiments().demo(demo)  # validate before the slow work
    if record is not None:
        ensure_writable_dir(record.parent)
    result = replay_demo(demo, cfg, seed, record)
    typer.echo(to_json({"demo": demo, "seed": seed, **result.to_dict()}))
    if record is not None:
        typer.echo(f"recorded {record}", err=True)


@app.command("robustness")
def robustness_cmd(
    demo: str = typer.Option(..., "--demo", help="Demo name (see `naf-bench list`), or 'all'."),
    perturbations: int = typer.Option(20, "--perturbations", help="Perturbations per level (palm offsets 0.5, 1, 2 cm; rotations 5, 10 deg)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output folder (default: results/figures/robustness)."),
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Run a demo's grasp with its palm moved or turned and draw success against perturbation (<demo>.png, <demo>.json)."""
    from naf_bench.eval.robustness import ROBUSTNESS_DIR, demo_names, write_robustness

    cfg = _config(set_)
    names = demo_names(demo)  # validated (with the demo files) before anything is written
    for path in write_robustness(names, cfg, perturbations, out if out is not None else ROBUSTNESS_DIR, log=typer.echo):
        typer.echo(f"wrote {path}")


@app.command("robot-figures")
def robot_figures_cmd(
    out: Path = typer.Option(Path("results/figures"), "--out", help="Output folder (created if missing)."),
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Draw the UR10e + Shadow Hand at the table (robot.png) and the hand's query points (hand_query_points.png)."""
    from naf_bench.robot.figures import write_robot_figures

    for path in write_robot_figures(_config(set_), out):
        typer.echo(f"wrote {path}")


def _check_method(name: str) -> None:
    from naf_bench.methods import METHODS

    METHODS.get(name)


@app.command("run")
@run_options("backbone", "device", "workers", "threads", "executor", "ray_address", "plugins", "overrides")
def run_cmd(
    task: str = typer.Option("monkey_in_context", "--task", help="Test task; its first table row is run (see `naf-bench list`)."),
    method: str = typer.Option("naf", "--method", help="Method: naf, sparsedff, dff, oracle (the ceiling: ground truth), or one a --plugin registers."),
    demo: Optional[str] = typer.Option(None, "--demo", help="Pick the row of this test task with this demo."),
    trials: Optional[int] = typer.Option(None, "--trials", help="Number of trials (default: the row's 10)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="First trial seed (default: the row's seeds, 0-9)."),
    out: Path = typer.Option(Path("runs"), "--out", help="Results folder: records go to OUT/records/."),
    resume: bool = typer.Option(False, "--resume", help="Finish an interrupted run: keep its records, run the rest."),
    record: Optional[Path] = typer.Option(None, "--record", help="Folder for an MCAP recording of every trial."),
    options: RunOptions = RunOptions(),
) -> None:
    """Run one table row end to end: sense, pre-train (cached), transfer the demo grasp, lift-test; a record per trial."""
    from naf_bench.eval.demos import load_demo
    from naf_bench.eval.experiments import load_experiments, select_row, trial_seeds
    from naf_bench.eval.runs import check_resume, run_row, summarise
    from naf_bench.io import ensure_writable_dir
    from naf_bench.scene.tasks import TASKS

    cfg = options.config()
    _check_method(method)
    TASKS.get(task)
    row = select_row(load_experiments(), task, demo)
    seeds = trial_seeds(row, seed, trials)
    load_demo(row.demo)  # a missing demo file is bad input, found before any work
    check_resume(out, row, method, seeds, resume, cfg)  # refuses to overwrite before anything is written
    ensure_writable_dir(out)
    if record is not None:
        ensure_writable_dir(record)
    typer.echo(f"row {row.name}: method {method}, backbone {cfg.features.backbone}, seeds {seeds[0]}..{seeds[-1]}")
    records = run_row(row, method, seeds, cfg, out, resume=resume, workers=options.workers, threads=options.threads,
                      device=options.device, record_dir=record, plugins=options.plugins, log=typer.echo,
                      executor=options.executor, ray_address=options.ray_address)
    typer.echo(f"{method} on {row.name}: {summarise(records)}")
    typer.echo(f"records in {out / 'records'}")


@app.command("tables")
@run_options("backbone", "device", "workers", "threads", "executor", "ray_address", "plugins", "overrides")
def tables_cmd(
    methods: Optional[List[str]] = typer.Option(None, "--method", help="Methods to run (default: oracle, naf, sparsedff, dff)."),
    rows: Optional[List[str]] = typer.Option(None, "--row", help="Rows to run (default: all eleven)."),
    first_rows: Optional[int] = typer.Option(None, "--rows", help="Run only the first N of the rows (a quick check: --rows 1 --trials 2)."),
    trials: Optional[int] = typer.Option(None, "--trials", help="Trials per row (default: the row's 10)."),
    out: Path = typer.Option(Path("results"), "--out", help="Results folder (records, tables)."),
    rebuild_only: bool = typer.Option(False, "--rebuild-only", help="Run nothing: rebuild the tables from the records."),
    generalisation: bool = typer.Option(False, "--generalisation", help="Run every row on the held-out seed set of the experiments file instead of the rows' seeds, as a results folder of its own: OUT/generalisation/."),
    pictures: bool = typer.Option(True, "--pictures/--no-pictures", help="Draw the demo, the transferred grasp and its trajectory for each row's first seed (figures/rows/), and a typical success and failure of each method (figures/typical/)."),
    options: RunOptions = RunOptions(),
) -> None:
    """Run (or reuse) every row for every method as one sweep (its wall time kept in OUT/sweeps/) and write
    results/tables/ (Markdown and LaTeX, paper numbers beside)."""
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.tables import run_tables, write_row_pictures, write_tables, write_typical_pictures
    from naf_bench.io import ensure_writable_dir

    methods = methods or ["oracle", "naf", "sparsedff", "dff"]
    for m in methods:
        _check_method(m)
    cfg = options.config()
    if trials is not None and trials < 1:
        raise NafBenchError(f"--trials must be at least 1, got {trials}")
    exp = load_experiments()
    selected = [exp.row(r) for r in rows] if rows else list(exp.rows)
    if first_rows is not None:
        if first_rows < 1:
            raise NafBenchError(f"--rows must be at least 1, got {first_rows}")
        selected = selected[:first_rows]
    seeds, base = None, out
    if generalisation:
        if not exp.generalisation_seeds:
            raise NafBenchError("the experiments file has no [generalisation] seed set (seeds = [...])")
        seeds, out, pictures = exp.generalisation_seeds, out / "generalisation", False
    ensure_writable_dir(out)
    if not rebuild_only:
        run_tables(selected, methods, cfg, out, options, trials=trials, log=typer.echo, seeds=seeds)
    written = write_tables(exp, out, regeneration=not generalisation)
    if pictures:
        written += write_row_pictures(selected, methods, cfg, out) + write_typical_pictures(exp, methods, cfg, out)
    if generalisation:  # the regeneration's wall time and the generalisation blocks of the results folder's READMEs
        from naf_bench.eval.readme_blocks import refresh_readmes
        from naf_bench.eval.regeneration import write_regeneration

        written += write_regeneration(base) + refresh_readmes(base)
    for path in written:
        typer.echo(f"wrote {path}")


@app.command("ablate")
@run_options("backbone", "device", "workers", "threads", "executor", "ray_address", "overrides")
def ablate_cmd(
    trials: Optional[int] = typer.Option(None, "--trials", help="Evaluation scenes (default: the ablation's 10)."),
    counts: Optional[List[int]] = typer.Option(None, "--scenes", help="Numbers of pre-training scenes (default: 1 2 3 4)."),
    out: Path = typer.Option(Path("results"), "--out", help="Results folder: records in OUT/ablation/records/."),
    options: RunOptions = RunOptions(),
) -> None:
    """NAF with 1..N pre-training scenes, with and without the demo scene (paper Fig. 6): table and figure."""
    from naf_bench.eval.ablation import run_ablation
    from naf_bench.io import ensure_writable_dir

    cfg = options.config()
    ensure_writable_dir(out)
    for path in run_ablation(cfg, out, trials=trials, counts=counts, device=options.device, log=typer.echo,
                             workers=options.workers, threads=options.threads, executor=options.executor,
                             ray_address=options.ray_address):
        typer.echo(f"wrote {path}")


@app.command("sanity")
@run_options("backbone", "device", "workers", "threads", "executor", "ray_address", "plugins", "overrides")
def sanity_cmd(
    methods: Optional[List[str]] = typer.Option(None, "--method", help="Method, repeatable (default: those of the experiments file's sanity section)."),
    trials: Optional[int] = typer.Option(None, "--trials", help="Seeds per demo: the first N of the section's (default: all)."),
    out: Path = typer.Option(Path("results"), "--out", help="Results folder: records in OUT/sanity/records/, the table in OUT/sanity/README.md."),
    options: RunOptions = RunOptions(),
) -> None:
    """Every flaw of the synthetic features off, the target alone: every method should transfer every demo."""
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.sanity import run_sanity
    from naf_bench.io import ensure_writable_dir

    for m in methods or []:
        _check_method(m)
    cfg = options.config()
    ensure_writable_dir(out)
    for path in run_sanity(load_experiments(), cfg, out, options, methods=methods or None, trials=trials, log=typer.echo):
        typer.echo(f"wrote {path}")


@app.command("ablate-features")
@run_options("backbone", "device", "threads", "overrides")
def ablate_features_cmd(
    trials: Optional[int] = typer.Option(None, "--trials", help="Seeds per cell: the first N of the sweep's (default: all)."),
    flaws: Optional[List[str]] = typer.Option(None, "--flaw", help="Flaw to sweep, repeatable (default: every flaw of the experiments file's feature_ablation section)."),
    methods: Optional[List[str]] = typer.Option(None, "--method", help="Method, repeatable (default: those of that section)."),
    rows: Optional[List[str]] = typer.Option(None, "--row", help="Experiment row, repeatable (default: those of that section)."),
    levels: Optional[List[float]] = typer.Option(None, "--level", help="Multiple of each flaw's default, repeatable (default: those of that section)."),
    lift: bool = typer.Option(True, "--lift/--no-lift", help="Also run full trials with the lift test at the lift levels."),
    out: Path = typer.Option(Path("results"), "--out", help="Results folder: records in OUT/feature_ablation/records/."),
    options: RunOptions = RunOptions(),
) -> None:
    """Each synthetic-backbone flaw swept from none to twice its default, for every method: table and figure."""
    from naf_bench.eval.feature_ablation import run_feature_ablation
    from naf_bench.io import ensure_writable_dir

    from naf_bench.eval.experiments import load_experiments

    cfg = options.config()
    row_specs = [load_experiments().row(name) for name in rows] if rows else None  # unknown names list the rows
    ensure_writable_dir(out)
    for path in run_feature_ablation(cfg, out, rows=row_specs, methods=methods or None, flaws=flaws or None,
                                     levels=levels or None, lift=lift, trials=trials, device=options.device,
                                     log=typer.echo):
        typer.echo(f"wrote {path}")


@app.command("report")
def report_cmd(
    records: Path = typer.Option(Path("results/records"), "--records", help="Folder of per-trial records (<row>/<method>/seed_NNN.json)."),
    out: Path = typer.Option(Path("report"), "--out", help="Output folder (created; an earlier report there is replaced, any other non-empty folder refused)."),
    mcap: Optional[Path] = typer.Option(None, "--mcap", help="Folder of MCAP recordings to link (naf-bench run --record); seed_NNN.mcap beside a record is found anyway."),
) -> None:
    """Write a static HTML report of the records: tables with the paper and the oracle, Wilson bars, the outcome
    chart, a page per trial; open OUT/index.html in a browser (no server)."""
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.report import write_report

    summary = write_report(records, out, load_experiments(), mcap_dir=mcap, log=typer.echo)
    typer.echo(f"wrote {summary.out / 'index.html'}: {summary.trials} trial pages, {summary.mcaps} recordings, "
               f"{summary.files} files, {summary.bytes / 1e6:.1f} MB in {summary.seconds:.1f} s")


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point: run the CLI, turning bad input into a message and exit status 2."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        app(args=argv, standalone_mode=False)
    except NafBenchError as exc:
        typer.echo(f"naf-bench: error: {exc}", err=True)
        return 2
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        typer.echo("naf-bench: aborted", err=True)
        return 130
    except Exception as exc:  # click usage errors
        import click

        if isinstance(exc, click.ClickException):
            exc.show()
            return 2
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The ``naf-bench`` command line. The only module that reads argv or exits.

Defaults come from the dataclasses in :mod:`naf_bench.config`; any field can
be overridden with ``--set section.field=value`` (``naf-bench config`` lists
them). Bad input exits with status 2 and a message naming what is allowed.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import List, Optional

import typer

from naf_bench.errors import NafBenchError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="naf-bench: one-shot dexterous grasp transfer (NAF, SparseDFF, DFF) as MuJoCo lift tests.",
)

SetOption = typer.Option(None, "--set", help="Override a config field: section.field=value (see `naf-bench config`).")


def _config(overrides: Optional[List[str]]):
    from naf_bench.config import BenchConfig, apply_overrides

    return apply_overrides(BenchConfig(), overrides or [])


def _echo_table(title: str, rows: list[tuple[str, str]]) -> None:
    typer.echo(f"{title}:")
    width = max((len(a) for a, _ in rows), default=0)
    for name, doc in rows:
        typer.echo(f"  {name.ljust(width)}  {doc}")


@app.command("list")
def list_cmd() -> None:
    """List the registered tasks, methods and backbones."""
    from naf_bench.scene.tasks import TASKS

    _echo_table("tasks", [(n, TASKS.get(n).description) for n in TASKS])
    from naf_bench.features.backbones import BACKBONES

    _echo_table("backbones", [(n, BACKBONES.get(n).description) for n in BACKBONES])
    from naf_bench.methods import METHODS

    _echo_table("methods", [(n, METHODS.get(n).description) for n in METHODS])
    from naf_bench.eval.experiments import load_experiments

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

    ensure_writable_dir(out.parent if str(out.parent) else Path("."))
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
    from naf_bench.scene.pictures import scene_picture_png
    from naf_bench.scene.tasks import TASKS, scene_for
    from naf_bench.scene.world import build_world

    cfg = _config(set_)
    refs, seen = [], {}
    for item in task:  # validate everything before writing anything
        name, sep, own = item.partition(":")
        if sep and not own.lstrip("-").isdigit():
            raise NafBenchError(f"--task {item!r}: expected NAME or NAME:SEED")
        refs.append((TASKS.get(name), int(own) if sep else seed + seen.get(name, 0)))
        seen[name] = seen.get(name, 0) + (0 if sep else 1)
    ensure_writable_dir(out.parent if str(out.parent) else Path("."))
    panels = []
    for t, s in refs:
        world = build_world(scene_for(t, s, cfg.world), cfg.world, cfg.camera)
        panels.append((f"{t.name}:{s}", world))
    atomic_write_bytes(out, scene_picture_png(panels, title=title))
    typer.echo(f"wrote {out}")


@app.command("field")
def field_cmd(
    task: str = typer.Option(..., "--task", help="Task name (see `naf-bench list`)."),
    method: str = typer.Option(..., "--method", help="Field kind: dff, sparsedff or naf."),
    backbone: Optional[str] = typer.Option(None, "--backbone", help="Feature backbone (default: features.backbone, i.e. synthetic)."),
    seed: int = typer.Option(0, "--seed", help="Scene seed."),
    pretrain_seeds: str = typer.Option("1000,1001,1002,1003", "--pretrain-seeds", help="Seeds of the same task that pre-train naf and sparsedff (comma separated)."),
    demo: Optional[str] = typer.Option(None, "--demo", help="Demo whose hand's energy is sliced (default: the first experiment row testing --task, else a demo made in --task; 'none' skips)."),
    out: Path = typer.Option(..., "--out", help="Output folder (created if missing)."),
    threads: int = typer.Option(1, "--threads", help="Torch threads (1 is fastest on the shared 2-core machine)."),
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Draw a scene's feature field: the cloud coloured by the PCA of its features, and 2D slices of a demo hand's energy."""
    import dataclasses

    from naf_bench.io import ensure_writable_dir
    from naf_bench.scene.tasks import TASKS

    cfg = _config(set_)
    _set_threads(threads)
    if backbone:
        cfg = dataclasses.replace(cfg, features=dataclasses.replace(cfg.features, backbone=backbone))
    try:
        seeds = tuple(int(s) for s in pretrain_seeds.split(",") if s.strip())
    except ValueError:
        raise NafBenchError(f"--pretrain-seeds expects comma-separated integers, got {pretrain_seeds!r}") from None
    from naf_bench.features.backbones import make_backbone
    from naf_bench.fields.registry import FIELDS
    from naf_bench.fields.show import write_field_pictures

    if FIELDS.get(method).needs_pretraining and not seeds:  # validate everything before the slow work
        raise NafBenchError(f"method {method!r} needs at least one --pretrain-seeds seed")
    bb = make_backbone(cfg.features)
    task_obj = TASKS.get(task)
    demo_hand = _field_demo(task, demo)
    out_dir = ensure_writable_dir(out)
    written = write_field_pictures(task_obj, method, seed, cfg, bb, out_dir, seeds, demo=demo_hand)
    if demo_hand is None and (demo or "").lower() != "none":
        typer.echo("no demo grasp for this task: energy slices skipped (pass --demo NAME)")
    typer.echo(f"wrote {len(written)} files to {out_dir}")


def _field_demo(task: str, demo: Optional[str]):
    """The demo whose energy `naf-bench field` slices, as a DemoHand, or None."""
    from naf_bench.eval.demos import demo_path, load_demo
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.fields.show import DemoHand
    from naf_bench.scene.tasks import TASKS

    if demo is not None and demo.lower() == "none":
        return None
    exp = load_experiments()
    if demo is None:
        names = [r.demo for r in exp.rows_for_test(task)] + [d.name for d in exp.demos if d.task == task]
        names = [n for n in names if demo_path(n).is_file()]
        if not names:
            return None
        demo = names[0]
    d = load_demo(demo)
    return DemoHand(d.name, TASKS.get(d.task), d.seed, d.grasp.position, d.grasp.rotation, d.grasp.joints)


@app.command("make-demos")
def make_demos_cmd(
    only: Optional[List[str]] = typer.Option(None, "--only", help="Synthesise only this demo (repeatable); default: all."),
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Synthesise the demo grasps by optimisation against the object geometry; keep those that pass the lift test."""
    from naf_bench.eval.demos import DEMO_DIR, make_demos
    from naf_bench.io import ensure_writable_dir

    cfg = _config(set_)
    ensure_writable_dir(DEMO_DIR)
    found = make_demos(only, cfg, log=typer.echo)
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
        ensure_writable_dir(record.parent if str(record.parent) else Path("."))
    result = replay_demo(demo, cfg, seed, record)
    typer.echo(to_json({"demo": demo, "seed": seed, **result.to_dict()}))
    if record is not None:
        typer.echo(f"recorded {record}", err=True)


@app.command("robot-figures")
def robot_figures_cmd(
    out: Path = typer.Option(Path("results/figures"), "--out", help="Output folder (created if missing)."),
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Draw the UR10e + Shadow Hand at the table (robot.png) and the hand's query points (hand_query_points.png)."""
    from naf_bench.robot.figures import write_robot_figures

    for path in write_robot_figures(_config(set_), out):
        typer.echo(f"wrote {path}")


def _load_plugins(plugins: Optional[List[str]]) -> None:
    """Import user modules that register their own methods, backbones, fields or tasks."""
    import importlib

    for name in plugins or []:
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise NafBenchError(f"cannot import plugin module {name!r}: {exc}") from None


def _trial_setup(method: str, backbone: Optional[str], device: str, set_, plugins):
    """Validated config, method and device for the commands that run trials (nothing written yet)."""
    import dataclasses

    _load_plugins(plugins)
    from naf_bench.features.backbones import BACKBONES
    from naf_bench.methods import METHODS

    cfg = _config(set_)
    METHODS.get(method)
    if backbone is not None:
        BACKBONES.get(backbone)
        cfg = dataclasses.replace(cfg, features=dataclasses.replace(cfg.features, backbone=backbone))
    if device != "cpu":
        import torch

        if not device.startswith("cuda") or not torch.cuda.is_available():
            raise NafBenchError(f"device {device!r} is not available; allowed: cpu" + (", cuda" if torch.cuda.is_available() else ""))
    return cfg


PluginOption = typer.Option(None, "--plugin", help="Import this module first (it may register methods, backbones, fields).")
ThreadsOption = typer.Option(1, "--threads", help="Torch threads per process (1 is fastest with --workers 2 on a 2-core machine).")


def _set_threads(threads: int) -> None:
    if threads < 1:
        raise NafBenchError(f"--threads must be at least 1, got {threads}")
    import torch

    # oversubscribed OpenMP threads spin against each other; each worker process already sets 1
    torch.set_num_threads(threads)


@app.command("run")
def run_cmd(
    task: str = typer.Option("monkey_in_context", "--task", help="Test task; its first table row is run (see `naf-bench list`)."),
    method: str = typer.Option("naf", "--method", help="Method: naf, sparsedff, dff, or one a --plugin registers."),
    demo: Optional[str] = typer.Option(None, "--demo", help="Pick the row of this test task with this demo."),
    trials: Optional[int] = typer.Option(None, "--trials", help="Number of trials (default: the row's 10)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="First trial seed (default: the row's seeds, 0-9)."),
    backbone: Optional[str] = typer.Option(None, "--backbone", help="Feature backbone (default: synthetic)."),
    out: Path = typer.Option(Path("runs"), "--out", help="Results folder: records go to OUT/records/."),
    resume: bool = typer.Option(False, "--resume", help="Finish an interrupted run: keep its records, run the rest."),
    record: Optional[Path] = typer.Option(None, "--record", help="Folder for an MCAP recording of every trial."),
    workers: int = typer.Option(1, "--workers", help="Trials in parallel (local processes)."),
    device: str = typer.Option("cpu", "--device", help="Torch device for fields and optimisation: cpu or cuda."),
    threads: int = ThreadsOption,
    plugin: Optional[List[str]] = PluginOption,
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Run one table row end to end: sense, pre-train (cached), transfer the demo grasp, lift-test; a record per trial."""
    _set_threads(threads)
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.io import ensure_writable_dir

    cfg = _trial_setup(method, backbone, device, set_, plugin)
    exp = load_experiments()
    from naf_bench.scene.tasks import TASKS

    TASKS.get(task)
    rows = exp.rows_for_test(task)
    if not rows:
        tested = sorted({r.test for r in exp.rows})
        raise NafBenchError(f"task {task!r} is the test task of no table row; test tasks: {', '.join(tested)}")
    if demo is not None:
        exp.demo(demo)
        rows = [r for r in rows if r.demo == demo]
        if not rows:
            demos = sorted({r.demo for r in exp.rows_for_test(task)})
            raise NafBenchError(f"no row tests {task!r} with demo {demo!r}; its demos: {', '.join(demos)}")
    row = rows[0]
    if trials is not None and trials < 1:
        raise NafBenchError(f"--trials must be at least 1, got {trials}")
    if workers < 1:
        raise NafBenchError(f"--workers must be at least 1, got {workers}")
    first = row.seeds[0] if seed is None else seed
    count = len(row.seeds) if trials is None else trials
    seeds = list(range(first, first + count)) if (seed is not None or trials is not None) else list(row.seeds)
    from naf_bench.eval.demos import load_demo
    from naf_bench.eval.trials import check_resume, run_row, summarise

    load_demo(row.demo)  # a missing demo file is bad input, found before any work
    check_resume(out, row, method, seeds, resume, cfg)  # refuses to overwrite before anything is written
    ensure_writable_dir(out)
    if record is not None:
        ensure_writable_dir(record)
    typer.echo(f"row {row.name}: method {method}, backbone {cfg.features.backbone}, seeds {seeds[0]}..{seeds[-1]}")
    records = run_row(row, method, seeds, cfg, out, resume=resume, workers=workers, device=device, record_dir=record, log=typer.echo)
    typer.echo(f"{method} on {row.name}: {summarise(records)}")
    typer.echo(f"records in {out / 'records'}")


@app.command("tables")
def tables_cmd(
    methods: Optional[List[str]] = typer.Option(None, "--method", help="Methods to run (default: naf, sparsedff, dff)."),
    rows: Optional[List[str]] = typer.Option(None, "--row", help="Rows to run (default: all eleven)."),
    trials: Optional[int] = typer.Option(None, "--trials", help="Trials per row (default: the row's 10)."),
    out: Path = typer.Option(Path("results"), "--out", help="Results folder (records, tables)."),
    rebuild_only: bool = typer.Option(False, "--rebuild-only", help="Run nothing: rebuild the tables from the records."),
    pictures: bool = typer.Option(True, "--pictures/--no-pictures", help="Draw the demo, the transferred grasp and its trajectory for each row's first seed."),
    backbone: Optional[str] = typer.Option(None, "--backbone", help="Feature backbone (default: synthetic)."),
    workers: int = typer.Option(1, "--workers", help="Trials in parallel (local processes)."),
    device: str = typer.Option("cpu", "--device", help="Torch device: cpu or cuda."),
    threads: int = ThreadsOption,
    plugin: Optional[List[str]] = PluginOption,
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Run (or reuse) every row for every method and write results/tables/ (Markdown and LaTeX, paper numbers beside)."""
    _set_threads(threads)
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.tables import write_tables
    from naf_bench.io import ensure_writable_dir

    methods = methods or ["naf", "sparsedff", "dff"]
    cfg = None
    for m in methods:
        cfg = _trial_setup(m, backbone, device, set_, plugin)
    exp = load_experiments()
    selected = [exp.row(r) for r in rows] if rows else list(exp.rows)
    ensure_writable_dir(out)
    if not rebuild_only:
        from naf_bench.eval.trials import run_row, summarise

        for row in selected:
            seeds = list(row.seeds[: trials]) if trials else list(row.seeds)
            for m in methods:
                records = run_row(row, m, seeds, cfg, out, resume=True, workers=workers, device=device, log=typer.echo)
                typer.echo(f"{m:>9} | {row.name}: {summarise(records)}")
    for path in write_tables(exp, out):
        typer.echo(f"wrote {path}")
    if pictures:
        from naf_bench.eval.pictures import transfer_figure
        from naf_bench.eval.records import record_path, slug
        from naf_bench.io import atomic_write_bytes

        folder = ensure_writable_dir(out / "figures" / "rows")
        for row in selected:
            for m in methods:
                rec = record_path(out, row.name, m, row.seeds[0])
                if rec.is_file():
                    path = folder / f"{slug(row.name)}__{m}.png"
                    atomic_write_bytes(path, transfer_figure(rec, cfg))
                    typer.echo(f"wrote {path}")


@app.command("ablate")
def ablate_cmd(
    trials: Optional[int] = typer.Option(None, "--trials", help="Evaluation scenes (default: the ablation's 10)."),
    counts: Optional[List[int]] = typer.Option(None, "--scenes", help="Numbers of pre-training scenes (default: 1 2 3 4)."),
    out: Path = typer.Option(Path("results"), "--out", help="Results folder: records in OUT/ablation/records/."),
    backbone: Optional[str] = typer.Option(None, "--backbone", help="Feature backbone (default: synthetic)."),
    device: str = typer.Option("cpu", "--device", help="Torch device: cpu or cuda."),
    threads: int = ThreadsOption,
    set_: Optional[List[str]] = SetOption,
) -> None:
    """NAF with 1..N pre-training scenes, with and without the demo scene (paper Fig. 6): table and figure."""
    _set_threads(threads)
    from naf_bench.eval.ablation import run_ablation
    from naf_bench.io import ensure_writable_dir

    cfg = _trial_setup("naf", backbone, device, set_, None)
    ensure_writable_dir(out)
    for path in run_ablation(cfg, out, trials=trials, counts=counts, device=device, log=typer.echo):
        typer.echo(f"wrote {path}")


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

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
    from naf_bench.sim.tasks import TASKS

    _echo_table("tasks", [(n, TASKS.get(n).description) for n in TASKS])
    from naf_bench.features.backbones import BACKBONES

    _echo_table("backbones", [(n, BACKBONES.get(n).description) for n in BACKBONES])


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
    from naf_bench.sim.tasks import TASKS

    cfg = _config(set_)
    task_obj = TASKS.get(task)  # validate everything before writing anything
    out_dir = ensure_writable_dir(out)
    from naf_bench.sim.export import write_observation
    from naf_bench.sim.sensing import observe

    obs = observe(task_obj, seed, cfg)
    written = write_observation(obs, out_dir, title=f"{task} seed {seed}: {len(obs.cloud)} points")
    typer.echo(f"{task} seed {seed}: {len(obs.fused)} fused points, {len(obs.cloud)} after segmentation and downsampling")
    typer.echo(f"wrote {len(written)} files to {out_dir}")


@app.command("robot-figures")
def robot_figures_cmd(
    out: Path = typer.Option(Path("results/figures"), "--out", help="Output folder (created if missing)."),
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Draw the UR10e + Shadow Hand at the table (robot.png) and the hand's query points (hand_query_points.png)."""
    from naf_bench.sim.robot_figures import write_robot_figures

    for path in write_robot_figures(_config(set_), out):
        typer.echo(f"wrote {path}")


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
    from naf_bench.sim.scenes import scene_picture_png
    from naf_bench.sim.sensing import seed_streams
    from naf_bench.sim.tasks import TASKS
    from naf_bench.sim.world import build_world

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
        scene = t.sample_scene(seed_streams(s, 3)[0])  # the scene stream observe() uses
        world = build_world(scene, cfg.world, cfg.camera)
        world.settle(cfg.world.settle_time_s)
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
    out: Path = typer.Option(..., "--out", help="Output folder (created if missing)."),
    set_: Optional[List[str]] = SetOption,
) -> None:
    """Draw a scene's feature field: the cloud coloured by the PCA of its features (raw and through the field)."""
    import dataclasses

    from naf_bench.io import ensure_writable_dir
    from naf_bench.sim.tasks import TASKS

    cfg = _config(set_)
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
    out_dir = ensure_writable_dir(out)
    written = write_field_pictures(task_obj, method, seed, cfg, bb, out_dir, seeds)
    typer.echo(f"wrote {len(written)} files to {out_dir}")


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

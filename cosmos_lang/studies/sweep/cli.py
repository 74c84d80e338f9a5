"""`cosmos sweep FILE`: the command over ``cosmos_lang.studies.sweep`` (docs/sweep.md).

Exit codes: 0 the sweep ran (faults are results), 2 a bad axis or option, 130
interrupted (the finished rows are kept; the same command does the rest).
"""

from __future__ import annotations

import math
import os
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from cosmos_lang.language.params import suggest
from cosmos_lang.studies.sweep.axes import SweepError, builtin_axes
from cosmos_lang.studies.sweep.execute import FIGURES, STATUS_OK
from cosmos_lang.studies.sweep.results import columns, default_out, n_steps_of, number
from cosmos_lang.studies.sweep.run import run_sweep
from cosmos_lang.studies.sweep.spec import SweepSpec
from cosmos_lang.studies.sweep.validate import load_toml, make_spec

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
RANK_DEFAULT = "error_N"


def add_arguments(p: Any) -> None:
    """The options of `cosmos sweep` (docs/sweep.md)."""
    p.add_argument("file", help="the task script (.cos), or a sweep file (.toml)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUES",
                   help="an axis: a list a,b,c, a range a..b:n (a..b:n:log), or whole "
                        "numbers a..b; NAME is a top-level let of the script or a built-in "
                        "axis (--axes lists them); repeatable")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="hold a let or a built-in axis at one value for every run")
    p.add_argument("--sample", default=None, metavar="grid|random:N",
                   help="every combination (grid, the default) or N seeded random draws")
    p.add_argument("--sample-seed", type=int, default=None, metavar="S",
                   help="seed of the random sampling (default 0)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: all cores; 0: in this process)")
    p.add_argument("--ray", default=None, metavar="auto|ADDRESS",
                   help="run as Ray tasks on a cluster (auto: the running one, else a "
                        "local instance)")
    p.add_argument("--batch", type=int, default=None, metavar="N",
                   help="runs per Ray task (default: about four tasks per CPU)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default: NAME.sweep beside the script NAME.cos)")
    p.add_argument("--fresh", action="store_true",
                   help="start over in the output folder (else finished runs are skipped)")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="wall-clock limit per run, s (default 120; a failed row past it)")
    p.add_argument("--max-time", type=float, default=None, metavar="S",
                   help="simulated-time cap per run, s")
    p.add_argument("--plot", action="append", default=[], metavar="METRIC",
                   help="a heat map over two axes (a line over one) of METRIC, written "
                        "to DIR/METRIC.png; repeatable")
    p.add_argument("--plot-axes", default=None, metavar="X,Y[,FACET]",
                   help="the axes of the plot (default: the first varying ones)")
    p.add_argument("--rank", default=None, metavar="METRIC",
                   help=f"the figure the summary's best and worst runs are ranked by "
                        f"(lowest best; default {RANK_DEFAULT})")
    p.add_argument("--axes", action="store_true", help="list the built-in axes and exit")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def spec_from_args(args: Any) -> tuple[SweepSpec, dict[str, Any]]:
    """The spec of a `cosmos sweep` command line (a sweep file's values under the options)."""
    from cosmos_lang.language.compiler import read_script
    from cosmos_lang.language.params import parse_assignment

    script = args.file
    params: dict[str, Any] = {}
    fixed: dict[str, Any] = {}
    conf: dict[str, Any] = {}
    if str(args.file).endswith(".toml"):
        data = load_toml(args.file)
        if "script" not in data:
            raise SweepError(f"{args.file}: no 'script' (the path of the .cos, relative to "
                             "the sweep file)")
        script = str(Path(args.file).parent / str(data["script"]))
        params = dict(data.get("params", {}))
        fixed = dict(data.get("fixed", {}))
        conf = dict(data.get("sweep", {}))
    for a in args.param:
        name, value = parse_assignment(a, "--param")
        if name in params:
            raise SweepError(f"--param {name}: given twice")
        params[name] = value
    for a in args.set:
        name, value = parse_assignment(a, "--set")
        fixed[name] = value
    for n in fixed:
        if n in params:
            raise SweepError(f"--set {n}: also an axis (--param {n})")
    sample = args.sample or str(conf.get("sample", "grid"))
    runs = conf.get("runs")
    if sample.startswith("random"):
        _, _, n = sample.partition(":")
        if n:
            try:
                runs = int(n)
            except ValueError:
                raise SweepError(f"--sample {sample}: expected random:N") from None
        sample = "random"
    timeout = args.timeout if args.timeout is not None else conf.get("timeout_s", 120.0)
    spec = make_spec(
        script, params, text=read_script(script), sample=sample, runs=runs,
        sample_seed=args.sample_seed if args.sample_seed is not None else int(
            conf.get("seed", 0)),
        timeout_s=timeout, fixed=fixed,
        max_time_s=args.max_time if args.max_time is not None else conf.get("max_time_s"),
    )
    return spec, conf


def _params_text(row: Mapping[str, Any], spec: SweepSpec) -> str:
    def g(v: Any) -> str:
        x = number(v)
        return f"{x:.6g}" if (math.isfinite(x) and not isinstance(v, str)) or (
            isinstance(v, str) and v.replace(".", "", 1).lstrip("-").isdigit()) else str(v)

    return " ".join(f"{a.name}={g(row.get(a.name))}" for a in spec.axes)


def summary_table(rows: Sequence[Mapping[str, Any]], spec: SweepSpec, rank: str,
                  n: int = 3) -> Any:
    """The end-of-sweep table: status counts, then the best and worst runs by ``rank``."""
    from rich.table import Table

    statuses = Counter(str(r.get("status")) for r in rows)
    words = ", ".join(f"{k} {v}" for k, v in sorted(statuses.items(),
                                                     key=lambda kv: (kv[0] != "ok", kv[0])))
    t = Table(title=f"{len(rows)} runs: {words}", title_justify="left")
    t.add_column("", style="dim")
    t.add_column("run", justify="right")
    t.add_column("parameters")
    t.add_column("status")
    t.add_column(rank, justify="right")
    t.add_column("bounces", justify="right")
    ok = [r for r in rows if r.get("status") == STATUS_OK and math.isfinite(number(r.get(rank)))]
    ok.sort(key=lambda r: (number(r.get(rank)), int(number(r.get("run")))))
    picks: list[tuple[str, Mapping[str, Any]]] = [("best", r) for r in ok[:n]]
    worst = [r for r in ok[::-1] if r not in ok[:n]][:n]
    picks += [("worst", r) for r in worst]
    for label, r in picks:
        t.add_row(label, str(r.get("run")), _params_text(r, spec), str(r.get("status")),
                  f"{number(r.get(rank)):.4g}", str(r.get("bounces", "")))
    failed = [r for r in rows if r.get("status") != STATUS_OK]
    for r in failed[:n]:
        line = f" line {r['fault_line']}" if r.get("fault_line") else ""
        t.add_row("failed", str(r.get("run")), _params_text(r, spec),
                  f"{r.get('status')}{line}", "", "")
    return t


def main(args: Any) -> int:
    """`cosmos sweep` with parsed ``args``; returns the exit code."""
    import sys

    from cosmos_lang.running.command import _console
    from runtime.knobs import KNOBS

    out, err = _console(sys.stdout), _console(sys.stderr)
    if args.axes:
        from rich.table import Table

        t = Table(title="built-in axes (and every top-level let of the script)",
                  title_justify="left")
        for c in ("axis", "values", "what"):
            t.add_column(c)
        for name, info in sorted(builtin_axes().items()):
            vals = ", ".join(info.choices) if info.kind == "choice" else (
                "whole number" if info.kind == "int" else "number" + (
                    f" ({', '.join(info.units)})" if info.units else ""))
            t.add_row(name, vals, info.help)
        scene = KNOBS["scene_param"]
        t.add_row(scene.axis_name, "the parameter's values with their unit (2mm, 30deg)",
                  f"{scene.what}: scene.dx, scene.angle, ...")
        out.print(t)
        return EXIT_OK
    try:
        spec, conf = spec_from_args(args)
        workers = args.workers if args.workers is not None else conf.get("workers")
        if workers is not None and int(workers) < 0:
            raise SweepError(f"--workers must be >= 0, got {workers}")
        metrics = list(args.plot)
        rank = args.rank or (metrics[0] if metrics else RANK_DEFAULT)
        cols = columns(spec, n_steps_of(spec))
        for m in [*metrics, rank]:
            if m not in cols:
                raise SweepError(f"'{m}' is no column of the results{suggest(m, cols)}; "
                                 f"figures: {', '.join(c for c in cols if c in FIGURES)}")
        plot_axes = None
        if args.plot_axes:
            from cosmos_lang.studies.sweep.plot import check_axes

            plot_axes = check_axes(spec, args.plot_axes.split(","))
    except SweepError as e:
        err.print(f"cosmos sweep: {e}", style="red", markup=False)
        return EXIT_USAGE
    out_dir = Path(args.out) if args.out else default_out(spec.script)
    live = out.is_terminal and not out.is_dumb_terminal and not args.quiet
    progress: Any = None
    task_id: Any = None
    faults = [0]

    def on_start(total: int, skipped: int) -> None:
        nonlocal progress, task_id
        if not args.quiet:
            engine = f"Ray ({args.ray})" if args.ray else (
                "this process" if workers == 0 else
                f"{workers or os.cpu_count()} worker processes")
            out.print(f"[bold]{spec.script}[/bold]: {total} runs "
                      f"({skipped} already in {out_dir}), on {engine}", highlight=False)
        if live:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            progress = Progress(TextColumn("[bold]sweep"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("{task.description}"), TimeElapsedColumn(),
                                TextColumn("ETA"), TimeRemainingColumn(), console=out,
                                transient=True)
            progress.start()
            task_id = progress.add_task("", total=total, completed=skipped)

    def on_row(row: dict[str, Any]) -> None:
        if row.get("status") != STATUS_OK:
            faults[0] += 1
        if progress is not None:
            progress.update(task_id, advance=1,
                            description=f"failed {faults[0]}" if faults[0] else "")

    try:
        outcome = run_sweep(spec, out_dir, workers=None if workers is None else int(workers),
                            ray=args.ray, batch=args.batch, fresh=args.fresh, on_row=on_row,
                            on_start=on_start)
    except SweepError as e:
        err.print(f"cosmos sweep: {e}", style="red", markup=False)
        return EXIT_USAGE
    finally:
        if progress is not None:
            progress.stop()
    rows = outcome.results.rows
    out.print(summary_table(rows, spec, rank))
    out.print(f"results: {outcome.results.csv_path} ({run_counts(outcome.ran, outcome.skipped)})",
              style="dim", markup=False)
    if outcome.results.parquet_path is not None:
        out.print(f"results: {outcome.results.parquet_path}", style="dim", markup=False)
    elif outcome.results.note:
        out.print(outcome.results.note, style="dim", markup=False)
    for m in metrics:
        from cosmos_lang.studies.sweep.plot import plot_metric

        path = out_dir / f"{m}.png"
        try:
            plot_metric(rows, spec, m, path, plot_axes)
        except SweepError as e:
            err.print(f"cosmos sweep: --plot {m}: {e}", style="red", markup=False)
            return EXIT_ERROR
        out.print(f"plot: {path}", style="dim", markup=False)
    if outcome.interrupted:
        err.print(f"interrupted: {len(rows)} of {len(spec.points())} runs are in "
                  f"{outcome.results.csv_path}; the same command does the rest",
                  style="yellow", markup=False)
        return EXIT_INTERRUPTED
    return EXIT_OK


def run_counts(ran: int, skipped: int) -> str:
    """``6 runs made now, 2 skipped as done`` (one run: ``1 run made now``)."""
    return f"{ran} run{'' if ran == 1 else 's'} made now, {skipped} skipped as done"

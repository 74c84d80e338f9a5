"""The ``cosmos`` command: compile, check, run, repl, identify, sweep, robots, scenes.

Exit codes: 0 fine, 1 the user's error (the script, a missing file), 2 bad
usage, 3 an internal error (traceback only with COSMOS_DEBUG=1).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import json
import os
import sys
import traceback
from collections.abc import Sequence
from types import ModuleType

from runtime import robots
from runtime.errors import CosmosError
from runtime.robots import RobotDescription

_LAZY = {"run": "cosmos_lang.running.command", "repl": "cosmos_lang.repl.prompt",
         "identify": "cosmos_lang.studies.identify", "sweep": "cosmos_lang.studies.sweep.cli"}


def _optional(name: str) -> ModuleType | None:
    try:
        return importlib.import_module(_LAZY[name])
    except ModuleNotFoundError as e:
        if e.name == _LAZY[name]:
            return None
        raise


def _color(stream: object) -> bool:
    return bool(getattr(stream, "isatty", lambda: False)()) and "NO_COLOR" not in os.environ


def _compile(args: argparse.Namespace) -> int:
    from cosmos_lang.language.compiler import Compiler, read_script
    from cosmos_lang.language.errors import render_all
    from cosmos_lang.language.listing import render_text, to_json
    from cosmos_lang.running.command import scene_keywords

    text = read_script(args.file)
    try:
        if args.robot is not None:
            robots.get(args.robot)
    except robots.RobotError as e:  # --robot: what `cosmos run --robot` would refuse
        print(f"cosmos {args.command}: {e}", file=sys.stderr)
        return 1
    sets = getattr(args, "set", None) or ()
    scene = scene_keywords(args)  # --scene, --scene-param, --tool, --noslip: as `cosmos run`
    if sets:  # the same overrides `cosmos run --set` would apply, checked the same way
        from cosmos_lang.language.params import ParamError, compile_with, parse_assignment

        try:
            c = compile_with(text, args.file, dict(parse_assignment(a) for a in sets),
                             robot=args.robot, k_env_N_m=args.k_env, **scene)
        except ParamError as e:
            print(f"cosmos {args.command}: {e}", file=sys.stderr)
            return 2
    else:
        c = Compiler(args.file, robot=args.robot, k_env_N_m=args.k_env, **scene)
        c.compile(text)
    if c.diagnostics:
        print(render_all(c.diagnostics, _color(sys.stderr)), file=sys.stderr)
    if args.command == "check":
        n = len(c.instructions)
        print(f"{args.file}: ok ({n} instruction{'' if n == 1 else 's'}, "
              f"{len(c.diagnostics)} warning{'' if len(c.diagnostics) == 1 else 's'})")  # fmt: skip
        return 0
    program = c.program()
    if args.robot is not None:  # the listing names the arm it was compiled for
        program = dataclasses.replace(
            program, setup=dataclasses.replace(program.setup, robot=args.robot))
    if args.json:
        print(json.dumps(to_json(program), indent=1))
    else:
        sys.stdout.write(render_text(program))
    return 0


def robot_record(r: RobotDescription) -> dict[str, object]:
    """One arm as plain data (``cosmos robots --json``): angles in degrees, SI else."""
    return {
        "name": r.name, "title": r.title, "joints": r.n_joints,
        "joint_names": list(r.joint_names),
        "home_deg": [round(v, 4) for v in r.home_deg],
        "lower_deg": [round(v, 4) for v in r.lower_deg],
        "upper_deg": [round(v, 4) for v in r.upper_deg],
        "velocity_limit_rad_s": list(r.velocity_limit_rad_s),
        "torque_limit_Nm": list(r.torque_limit_Nm),
        "effective_mass_home_kg": dict(r.effective_mass_home_kg),
        "damper_mass_home_kg": dict(r.damper_mass_home_kg),
        "friction_at_tool_N": r.friction_at_tool_N,
        "table_gap_m": r.table_gap_m,
        "flange_frame": r.flange_frame,
        "model_file": str(r.model_path),
        "source": r.source,
        "notes": list(r.notes),
        "default": r.name == robots.DEFAULT_ROBOT,
    }  # fmt: skip


def _robots(args: argparse.Namespace) -> int:
    """`cosmos robots [NAME|PATH ...] [--json]`: the arms (default: the built-in ones),
    their joints, limits, home, source. A bad name or descriptor: exit 1."""
    try:
        arms = [robots.get(n) for n in (args.arms or robots.names())]
    except robots.RobotError as e:
        print(f"cosmos robots: {e}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps([robot_record(r) for r in arms], indent=1))
        return 0
    from rich.console import Console
    from rich.table import Table

    t = Table(title="arms (cosmos run --robot NAME)", title_justify="left", show_lines=True)
    t.add_column("name", no_wrap=True)
    t.add_column("joints", justify="right")
    t.add_column("limits deg: lower .. upper (home)", no_wrap=True)
    t.add_column("mass at tool kg", no_wrap=True)
    t.add_column("source", ratio=1, min_width=20, overflow="fold")
    for r in arms:
        limits = "\n".join(f"q{i + 1} {lo:7.1f} .. {hi:6.1f}  ({h:6.1f})" for i, (lo, hi, h)
                           in enumerate(zip(r.lower_deg, r.upper_deg, r.home_deg,
                                            strict=True)))  # fmt: skip
        mass = "\n".join(f"{k} {v:.3g}" for k, v in r.effective_mass_home_kg.items())
        name = r.name + (" (default)" if r.name == robots.DEFAULT_ROBOT else "")
        t.add_row(f"{name}\n{r.title}", str(r.n_joints), limits, mass or "—", r.source)
    con = Console(highlight=False, no_color="NO_COLOR" in os.environ)
    if not con.is_terminal:
        con.width = max(con.width, 120)
    con.print(t)
    for r in arms:
        for note in r.notes:
            con.print(f"{r.name}: {note}", style="dim", markup=False)
    return 0


def _scenes(args: argparse.Namespace) -> int:
    """`cosmos scenes [NAME|PATH ...] [--json]`: the scenes (default: the built-in ones),
    each with its title, its parameters (unit, default, range) and what it is for; the
    text adds the tools. A bad name or scene file: exit 1."""
    from runtime import scenes
    from runtime.sensors import TOOL_ENDS

    try:
        found = [scenes.get(n) for n in (args.scenes or scenes.names())]
    except scenes.SceneError as e:
        print(f"cosmos scenes: {e}", file=sys.stderr)
        return 1
    records = [{**sc.record(), "default": sc.name == scenes.DEFAULT_SCENE} for sc in found]
    if args.json:
        print(json.dumps(records, indent=1))
        return 0
    from rich.console import Console
    from rich.table import Table

    t = Table(title="scenes (scene NAME [KEY VALUE ...], cosmos run --scene NAME "
                    "--scene-param KEY=VALUE)", title_justify="left", show_lines=True)
    t.add_column("name", no_wrap=True)
    t.add_column("parameters: unit, default (range)", no_wrap=True)
    t.add_column("what it is for", ratio=1, min_width=30, overflow="fold")
    for r, sc in zip(records, found, strict=True):
        params = "\n".join(f"{q.name} {q.unit}, {q.default:g} ({q.low:g}..{q.high:g})"
                           for q in sc.parameters) or "—"
        name = sc.name + (" (default)" if r["default"] else "")
        t.add_row(f"{name}\n{sc.title}", params, sc.purpose)
    tools = Table(title="tools (tool NAME, cosmos run --tool NAME)", title_justify="left")
    tools.add_column("name", no_wrap=True)
    tools.add_column("what it is", ratio=1, overflow="fold")
    tools.add_column("moments", no_wrap=True)
    for end in TOOL_ENDS.values():
        moments = ("about the surface's axes" + (", and its normal (static friction)"
                                                 if end.condim == 4 else "")
                   if end.flat else "none (a point)")
        tools.add_row(end.name + (" (default)" if end.name == "round" else ""), end.title,
                      moments)
    con = Console(highlight=False, no_color="NO_COLOR" in os.environ)
    if not con.is_terminal:
        con.width = max(con.width, 120)
    con.print(t)
    con.print(tools)
    for sc in found:
        for note in sc.notes:
            con.print(f"{sc.name}: {note}", style="dim", markup=False)
    return 0


_HELPS = {"run": "run a script on the simulated arm", "repl": "interactive session",
          "identify": "fit the contact model (k_e, m_eff, resonance) from an excitation",
          "sweep": "run a script over many parameters, in parallel"}


def build_parser(lazy: dict[str, ModuleType] | None = None) -> argparse.ArgumentParser:
    """The argument parser; ``lazy`` holds the run/repl modules already imported (their
    sub-parsers come from their own ``add_arguments``), the others get a placeholder."""
    p = argparse.ArgumentParser(prog="cosmos", description="COSMOS robot task language")
    sub = p.add_subparsers(dest="command")
    pc = sub.add_parser("compile", help="compile a script and print its instruction listing")
    pc.add_argument("file")
    pc.add_argument("--json", action="store_true", help="print the instructions as JSON")
    pk = sub.add_parser("check", help="check a script without running it")
    pk.add_argument("file")
    for q in (pc, pk):
        q.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="override a top-level 'let' (as `cosmos run --set`)")
    from cosmos_lang.running.command import (
        add_k_env_argument,
        add_robot_argument,
        add_scene_arguments,
    )

    for sp in (pc, pk):
        add_robot_argument(sp)
        add_k_env_argument(sp)
        add_scene_arguments(sp)
    pr = sub.add_parser("robots", help="list the arms (--robot NAME)")
    pr.add_argument("arms", nargs="*", metavar="NAME|PATH",
                    help="only these arms (a built-in name or a TOML descriptor; default all "
                         "the built-in ones)")
    pr.add_argument("--json", action="store_true", help="print the arms as a JSON list")
    ps = sub.add_parser("scenes", help="list the scenes (--scene NAME) and the tools (--tool)")
    ps.add_argument("scenes", nargs="*", metavar="NAME|PATH",
                    help="only these scenes (a built-in name or a TOML scene file; default all "
                         "the built-in ones)")
    ps.add_argument("--json", action="store_true", help="print the scenes as a JSON list")
    for name in _LAZY:
        sp = sub.add_parser(name, help=_HELPS[name])
        mod = (lazy or {}).get(name)
        if mod is not None:
            mod.add_arguments(sp)
        else:
            sp.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        argv = ["repl"]
    try:
        lazy: dict[str, ModuleType] = {}
        if argv[0] in _LAZY:  # import run/repl only when asked for (check stays light)
            mod = _optional(argv[0])
            if mod is None:
                print(f"cosmos {argv[0]}: not available yet", file=sys.stderr)
                return 2
            lazy[argv[0]] = mod
        parser = build_parser(lazy)
        if argv[0] in lazy:
            # Its own parser, so a bad option is reported with `cosmos run`'s usage
            # (through the top-level parser argparse blames `cosmos`).
            own = argparse.ArgumentParser(prog=f"cosmos {argv[0]}",
                                          description=_HELPS[argv[0]])
            lazy[argv[0]].add_arguments(own)
            args = own.parse_args(argv[1:])
            args.command = argv[0]
        else:
            args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 2
        if args.command in lazy:
            return int(lazy[args.command].main(args))
        if args.command == "robots":
            return _robots(args)
        if args.command == "scenes":
            return _scenes(args)
        return _compile(args)
    except SystemExit as e:  # argparse: usage errors are 2, --help is 0
        return int(e.code) if isinstance(e.code, int) else 2
    except CosmosError as e:
        from cosmos_lang.language.errors import LanguageError, render_all

        if isinstance(e, LanguageError):
            print(render_all(e.diagnostics, _color(sys.stderr)), file=sys.stderr)
        else:
            print(str(e), file=sys.stderr)
        return 1
    except BrokenPipeError:  # `cosmos compile x.cos | head`
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the flush at exit
        return 0
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        if os.environ.get("COSMOS_DEBUG") == "1":
            traceback.print_exc()
        else:
            print(f"cosmos: internal error: {type(e).__name__}: {e} "
                  f"(set COSMOS_DEBUG=1 for a traceback)", file=sys.stderr)  # fmt: skip
        return 3


if __name__ == "__main__":
    sys.exit(main())

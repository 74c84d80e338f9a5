"""`cosmos identify`: fit the contact model along the force axis (runtime/identify.py)
and print it — k_e, m_eff and, for the wrist, its first resonance, each with its
one-sigma uncertainty — or, with ``--json``, ``{"k_e_N_m", "m_eff_kg",
"resonance_hz"}`` (null where none) plus the uncertainties and the plant's values.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from runtime.instructions import Sensor
from runtime.rates import servo_rate_problem


def _rate(text: str) -> float:
    try:
        v = float(text.removesuffix("Hz").removesuffix("hz"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a rate: {text!r}") from None
    problem = servo_rate_problem(v)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `cosmos identify`."""
    from runtime.identify import IDENTIFY_SERVO_RATE_HZ

    p.add_argument("--sensor", choices=[s.value for s in Sensor], default="finger",
                   help="force sensor (default finger)")
    p.add_argument("--friction", choices=["on", "off"], default="on",
                   help="joint friction in the plant (default on; it biases m_eff up ~7 %%)")
    p.add_argument("--servo-rate", type=_rate, default=IDENTIFY_SERVO_RATE_HZ, metavar="HZ",
                   help=f"servo rate of the experiment (default {IDENTIFY_SERVO_RATE_HZ:g}: "
                        "the wrist's mode is near 150 Hz)")
    p.add_argument("--robot", default=None, metavar="NAME|FILE.toml",
                   help="the arm (a built-in name, `cosmos robots`, or a description file; "
                        "default the PUMA 560)")
    from cosmos_lang.running.command import add_scene_arguments

    add_scene_arguments(p)
    p.add_argument("--json", action="store_true", help="print the fit as JSON")
    hw = p.add_argument_group("a real arm (docs/hardware.md)")
    hw.add_argument("--connect", metavar="franka://HOST", default=None,
                    help="identify on a real arm, from where it stands over the table "
                         "(the servo rate is the robot's 1000 Hz)")
    hw.add_argument("--ft", metavar="netft://HOST[:PORT]", default=None,
                    help="with --connect: the Net F/T force sensor (else the robot's estimate)")


def scene_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The ``PlantConfig`` fields of ``--scene``, ``--scene-param``, ``--tool`` and
    ``--noslip``, checked as a script's run would check them (the compiler's, on an empty
    script: a bad scene, parameter or tool, or a scene in the arm, is its located error)."""
    from cosmos_lang.language.compiler import Compiler
    from cosmos_lang.running.command import scene_keywords
    from runtime.knobs import friction_noslip

    kw = scene_keywords(args)
    c = Compiler("<identify>", sensor=Sensor(args.sensor), robot=args.robot, **kw)
    c.compile("")
    s = c.setup
    out: dict[str, Any] = {"scene": s.scene, "scene_params": s.scene_params, "tool": s.tool}
    if friction_noslip(kw["noslip"], s.scene):
        out["friction_noslip"] = True
    return out


def to_dict(ident: Any) -> dict[str, Any]:
    """The fit as plain numbers (the --json output)."""
    res = ident.resonance_hz
    return {
        "sensor": ident.sensor,
        "servo_rate_hz": ident.servo_rate_hz,
        "k_e_N_m": ident.k_e_N_m.value,
        "m_eff_kg": ident.m_eff_kg.value,
        "resonance_hz": None if res is None else res.value,
        "sigma": {"k_e_N_m": ident.k_e_N_m.sigma, "m_eff_kg": ident.m_eff_kg.sigma,
                  "resonance_hz": None if res is None else res.sigma},
        "friction_N": ident.friction_N,
        "samples": ident.samples,
        "plant": dict(ident.truth),
    }


def _line(name: str, est: Any, unit: str, true: float | None, fmt: str) -> str:
    if est is None:
        plant = "" if true is None else f"  (plant: {true:{fmt}} {unit})"
        return f"{name:13s} none found{plant}"
    rel = 100.0 * est.relative
    s = f"{name:13s} {est.value:{fmt}} ± {est.sigma:{fmt}} {unit} ({rel:.1f} %)"
    if true is not None:
        s += f"  (plant: {true:{fmt}} {unit}, {100.0 * (est.value / true - 1.0):+.1f} %)"
    return s


def main(args: argparse.Namespace) -> int:
    from cosmos_lang.language.errors import LanguageError, render_all
    from runtime.errors import CosmosError
    from runtime.identify import identify

    session: Any = None
    try:
        if getattr(args, "connect", None) is not None:
            from cosmos_lang.running.session import Session, SessionOptions

            session = Session(SessionOptions(connect=args.connect, ft=args.ft,
                                             sensor=Sensor(args.sensor)))
            ident = identify(loop=session.simulation)
        else:
            plant = scene_overrides(args)
            ident = identify(Sensor(args.sensor), servo_rate_hz=args.servo_rate,
                             friction=args.friction == "on", robot=args.robot,
                             plant_overrides=plant)
    except LanguageError as e:
        print(render_all(e.diagnostics), file=sys.stderr)
        return 1
    except CosmosError as e:
        print(f"cosmos identify: {e}", file=sys.stderr)
        return 1
    finally:
        if session is not None:
            session.close()
    if args.json:
        print(json.dumps(to_dict(ident), indent=2))
        return 0
    t = ident.truth
    arm = f"{args.robot}, " if args.robot else ""
    if plant["scene"] != "table" or plant["tool"] != "round":
        arm += f"scene {plant['scene']}, tool {plant['tool']}, "
    print(f"contact model along z, {arm}{ident.sensor} sensor, servo {ident.servo_rate_hz:g} Hz, "
          f"friction {args.friction} ({ident.samples} sliding ticks in the mass fit)")
    print(_line("k_e", ident.k_e_N_m, "N/m", t.get("k_e_N_m"), ".4g"))
    print(_line("m_eff", ident.m_eff_kg, "kg", t.get("m_eff_kg"), ".3g"))
    print(_line("resonance", ident.resonance_hz, "Hz", t.get("resonance_hz"), ".4g"))
    print(f"{'friction':13s} {ident.friction_N:.2g} N (Coulomb, along z; not a plant value)")
    return 0

"""The user's sweep to a checked ``SweepSpec``: every axis, every fixed value, every let
value against the script, every rate pair against ``runtime.rates``, and the sweep file
(TOML). Everything is checked before anything runs (``SweepError``, a ``CosmosError``)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

from cosmos_lang.language.params import ParamError, suggest
from cosmos_lang.studies.sweep.axes import (
    SweepError,
    Value,
    builtin_axes,
    format_value,
    parse_axis,
)
from cosmos_lang.studies.sweep.spec import SweepSpec


def make_spec(script: str, params: Mapping[str, str | Sequence[Value]], *,
              text: str | None = None, sample: str = "grid", runs: int | None = None,
              sample_seed: int = 0, timeout_s: float | None = 120.0,
              max_time_s: float | None = None,
              fixed: Mapping[str, Value] | None = None) -> SweepSpec:
    """A checked ``SweepSpec``: every axis and every value of a script's let is checked
    against the script (``SweepError`` or the script's own compile error otherwise)."""
    from cosmos_lang.language.compiler import read_script
    from cosmos_lang.language.parser import parse

    text = read_script(script) if text is None else text
    tree = parse(text, script)
    from cosmos_lang.language.params import top_level_lets

    lets = list(top_level_lets(tree))
    if not params:
        raise SweepError("a sweep needs at least one axis (--param NAME=VALUES)")
    axes = tuple(parse_axis(n, v, lets, sample == "random") for n, v in params.items())
    fixed_vals: list[tuple[str, Value]] = []
    for n, v in (fixed or {}).items():
        a = parse_axis(n, [v] if not isinstance(v, str) else v, lets)
        if len(a.values) != 1:
            raise SweepError(f"{n}: a fixed value must be one value, got {v!r}")
        fixed_vals.append((n, a.values[0]))
    kind: Literal["grid", "random"]
    if sample == "grid":
        kind = "grid"
        if runs is not None:
            raise SweepError("--runs goes with random sampling (--sample random:N)")
    elif sample == "random":
        kind = "random"
        if runs is None or runs < 1:
            raise SweepError("random sampling needs the number of runs (--sample random:N)")
    else:
        raise SweepError(f"--sample {sample}: expected grid or random:N")
    if timeout_s is not None and not timeout_s > 0:
        raise SweepError(f"--timeout must be > 0 s, got {timeout_s}")
    spec = SweepSpec(script, text, axes, kind, runs, sample_seed, timeout_s, max_time_s,
                     tuple(fixed_vals))
    _check_lets(spec, tree)
    _check_rates(spec)
    _check_scene(spec)
    count = math.prod(len(a.values) for a in axes) if kind == "grid" else runs or 0
    if count > 1_000_000:
        raise SweepError(f"the sweep has {count} runs (over a million): narrow an axis")
    return spec


def _check_rates(spec: SweepSpec) -> None:
    """Every servo/dynamics rate pair the sweep can make runs (runtime.rates' rules)."""
    from cosmos_lang.language.compiler import Compiler
    from runtime import rates

    c = Compiler(spec.script)
    c.compile(spec.text)
    setup = c.setup
    by = {a.name: a for a in spec.axes}
    fixed = dict(spec.fixed)

    def values(name: str, script_value: float | None) -> list[tuple[float | None, str]]:
        if name in by:
            return [(float(v), f"--param {name}={v:g}") for v in by[name].values
                    if isinstance(v, int | float)]
        if name in fixed:
            return [(float(fixed[name]), f"--set {name}={fixed[name]}")]
        return [(script_value, f"the script's {name.replace('_', ' ')}")]

    for servo, s_where in values("servo_rate", setup.servo_rate_hz):
        servo_hz = servo if servo is not None else rates.DEFAULT_SERVO_RATE_HZ
        problem = rates.servo_rate_problem(servo_hz)
        if problem:
            raise SweepError(f"{s_where}: {problem}")
        for dyn, d_where in values("dynamics_rate", setup.dynamics_rate_hz):
            dyn_hz = dyn if dyn is not None else rates.default_dynamics_rate(servo_hz)
            problem = rates.dynamics_rate_problem(dyn_hz, servo_hz)
            if problem:
                raise SweepError(f"{s_where} with {d_where} ({dyn_hz:g} Hz): {problem}; "
                                 "sweep or set dynamics_rate too")


SCENE_AXES = ("scene", "tool", "noslip")
"""The axes of what the tool touches and with what (with ``scene.KEY``): checked by
compiling the script with each of their values."""


def _check_scene(spec: SweepSpec) -> None:
    """Each value of the scene's axes (``scene``, ``tool``, ``noslip``, ``scene.KEY``)
    compiles with the script, one axis at a time and the others at the script's or the
    fixed values: a parameter the scene does not have, a value out of its range or in the
    wrong unit, a scene in the arm at home are refused before anything runs, in the
    compiler's words (a random axis: the ends of its interval)."""
    from cosmos_lang.language.errors import LanguageError
    from cosmos_lang.language.params import compile_with
    from cosmos_lang.studies.sweep.execute import options_for

    axes = [a for a in spec.axes if a.name in SCENE_AXES or (
        a.info is not None and a.info.target == "scene")]
    fixed = {n: v for n, v in spec.fixed if n in SCENE_AXES or n.startswith("scene.")}
    for a in axes:
        vals = a.values if a.interval is None or spec.sample == "grid" else (
            format_value(a.interval[0], a.interval[2]), format_value(a.interval[1], a.interval[2]))
        for v in vals:
            _, options, _ = options_for({**fixed, a.name: v})
            try:
                compile_with(spec.text, spec.script, sensor=options.sensor,
                             robot=options.robot, scene=options.scene,
                             scene_params=options.scene_params, tool=options.tool,
                             noslip=options.friction_noslip)
            except LanguageError as e:
                first = next((d for d in e.diagnostics if d.is_error), None)
                words = first.message if first is not None else str(e)
                if words.startswith(("--scene", "--tool")):  # the option this axis is
                    words = words.partition(": ")[2]
                raise SweepError(f"--param {a.name}={v}: {words}") from None


def _check_lets(spec: SweepSpec, tree: Any) -> None:
    """Each value of each let axis compiles with the script (one at a time)."""
    from cosmos_lang.language.compiler import Compiler
    from cosmos_lang.language.params import apply_overrides

    fixed = {(n[4:] if n.startswith("let.") else n): str(v) for n, v in spec.fixed
             if n.startswith("let.") or n not in builtin_axes()}
    try:
        base = apply_overrides(tree, fixed, option="--set")
    except ParamError as e:
        raise SweepError(str(e)) from None
    for a in spec.axes:
        if not a.is_let:
            continue
        vals = a.values if a.interval is None or spec.sample == "grid" else (
            format_value(a.interval[0], a.interval[2]),)
        for v in vals:
            try:
                script = apply_overrides(base, {a.let_name: str(v)}, option="--param")
            except ParamError as e:
                raise SweepError(str(e)) from None
            Compiler(spec.script).compile_script(script)


def load_toml(path: str | Path) -> dict[str, Any]:
    """A sweep file: ``script``, ``[sweep]`` (sample, runs, seed, timeout_s, max_time_s,
    workers) and ``[params]`` (an axis per key: a list or a range string)."""
    import tomllib

    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as e:
        raise SweepError(f"cannot read the sweep file {path}: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise SweepError(f"{path}: not valid TOML: {e}") from None
    known = {"script", "sweep", "params", "fixed"}
    extra = set(data) - known
    if extra:
        name = sorted(extra)[0]
        raise SweepError(f"{path}: unknown key '{name}'{suggest(name, sorted(known))}; "
                         "expected script, [sweep], [params], [fixed]")
    sw = data.get("sweep", {})
    keys = {"sample", "runs", "seed", "timeout_s", "max_time_s", "workers"}
    for k in sw:
        if k not in keys:
            raise SweepError(f"{path}: unknown key [sweep] '{k}'{suggest(k, sorted(keys))}")
    return data

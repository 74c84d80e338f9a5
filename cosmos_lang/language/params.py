"""Parameters of a script: a top-level ``let`` overridden from outside (``--set NAME=VALUE``).

    script = parse(text, file)
    script = apply_overrides(script, {"press": "-30oz"}, option="--set")
    compiler = Compiler(file); compiler.compile_script(script)

The script's own ``let`` stays the default; an override replaces the value of the
*first* top-level ``let NAME = ...`` (a later rebinding such as ``let press = 2*press``
still sees it). The value is an expression of the language (``-30oz``, ``2.5in/s``,
``3``) and is checked like the script's own: it must parse, use no other names and
have the dimension of the script's value. An unknown name says "did you mean", a
bare number where the script wrote a unit says which unit to add. Every such error
is a ``ParamError`` (a ``CosmosError``) that names the option.

Works on the typed syntax tree only (``parser.parse``, ``syntax.LetStmt``,
``dataclasses.replace``) and the compiler's public API (``Compiler.compile_script``,
``Compiler.state.bindings``).
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from cosmos_lang.language import syntax as S  # noqa: N812 - the compiler's own short names
from cosmos_lang.language import units as U  # noqa: N812
from runtime.errors import CosmosError
from runtime.instructions import Sensor

if TYPE_CHECKING:
    from cosmos_lang.language.compiler import Compiler


class ParamError(CosmosError):
    """A bad ``--set`` / sweep parameter (the user's error, reported before anything runs)."""


def parse_assignment(text: str, option: str = "--set") -> tuple[str, str]:
    """``"press=-30oz"`` → ``("press", "-30oz")``."""
    name, eq, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if not eq or not name or not value:
        raise ParamError(f"{option} {text}: expected NAME=VALUE, e.g. {option} press=-30oz")
    return name, value


def top_level_lets(script: S.Script) -> dict[str, S.LetStmt]:
    """The first top-level ``let`` of each name, in script order."""
    out: dict[str, S.LetStmt] = {}
    for st in script.statements:
        if isinstance(st, S.LetStmt) and st.name not in out:
            out[st.name] = st
    return out


def suggest(name: str, choices: list[str] | tuple[str, ...]) -> str:
    """' (did you mean 'press'?)' or ''."""
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _value_of(name: str, value: str, file: str, option: str) -> tuple[S.Expr, U.Quantity]:
    """Parse and evaluate ``value`` alone (constants only): its expression and quantity."""
    from cosmos_lang.language.compiler import Compiler
    from cosmos_lang.language.parser import parse

    where = f"{option} {name}={value}"
    try:
        one = parse(f"let {name} = {value}\n", where)
    except CosmosError as e:
        raise ParamError(f"{where}: {value!r} is not a value of the language "
                         f"({_first_message(e)})") from None
    lets = [st for st in one.statements if isinstance(st, S.LetStmt)]
    if len(one.statements) != 1 or len(lets) != 1:
        raise ParamError(f"{where}: expected one value, e.g. -30oz")
    c = Compiler(where)
    try:
        c.compile_script(one)
    except CosmosError as e:
        raise ParamError(f"{where}: {_first_message(e)} (a value given outside the script "
                         "can use no names)") from None
    return lets[0].value, c.state.bindings[name]


def _first_message(e: CosmosError) -> str:
    diags = getattr(e, "diagnostics", None)
    if diags:
        return str(getattr(diags[0], "message", diags[0]))
    return str(e)


def script_values(script: S.Script, file: str, sensor: Sensor | None = None,
                  robot: str | None = None, plant: Mapping[str, Any] | None = None
                  ) -> dict[str, U.Quantity]:  # fmt: skip
    """The value of every binding at the end of the script, by compiling it (for the arm
    ``robot``, as ``--robot`` gives it; ``plant``: the scene and tool keywords of
    ``Compiler``)."""
    from cosmos_lang.language.compiler import Compiler

    c = Compiler(file, sensor=sensor, robot=robot, **(plant or {}))
    c.compile_script(script)
    return dict(c.state.bindings)


def apply_overrides(script: S.Script, overrides: Mapping[str, str], *,
                    option: str = "--set", sensor: Sensor | None = None,
                    robot: str | None = None, plant: Mapping[str, Any] | None = None
                    ) -> S.Script:  # fmt: skip
    """``script`` with the first top-level ``let`` of each name bound to the given value.

    Raises ``ParamError`` for an unknown name, a value that does not parse or uses
    names, or a value of another dimension than the script's (a bare number where
    the script has a unit included). The script's own compile errors propagate.
    """
    if not overrides:
        return script
    lets = top_level_lets(script)
    defaults: dict[str, U.Quantity] | None = None
    new_values: dict[str, S.Expr] = {}
    for name, value in overrides.items():
        if name not in lets:
            known = ", ".join(lets) if lets else "none"
            raise ParamError(f"{option} {name}={value}: the script has no top-level "
                             f"'let {name}'{suggest(name, list(lets))}; its lets: {known}")
        expr, q = _value_of(name, value, script.file, option)
        if defaults is None:
            defaults = script_values(script, script.file, sensor, robot, plant)
        own = defaults.get(name)
        st = lets[name]
        if own is not None and own.dim != q.dim:
            where = f"line {st.span.line}: {st.span.text.strip()}"
            if q.dim == U.NONE:
                unit = own.unit or U.SI_NAMES.get(own.dim, "")
                raise ParamError(
                    f"{option} {name}={value}: a bare number, but '{name}' is "
                    f"{U.dim_name(own.dim)} in the script ({where}); give its unit, "
                    f"e.g. {option} {name}={value}{unit}")
            raise ParamError(
                f"{option} {name}={value}: {U.dim_name(q.dim)}, but '{name}' is "
                f"{U.describe(own.dim)} in the script ({where})")
        new_values[name] = expr
    done: set[str] = set()
    statements: list[S.Stmt] = []
    for stmt in script.statements:
        if isinstance(stmt, S.LetStmt) and stmt.name in new_values and stmt.name not in done:
            done.add(stmt.name)
            statements.append(replace(stmt, value=new_values[stmt.name]))
        else:
            statements.append(stmt)
    return replace(script, statements=tuple(statements))


def compile_with(text: str, file: str, overrides: Mapping[str, str] | None = None, *,
                 sensor: Sensor | None = None, option: str = "--set",
                 robot: str | None = None, k_env_N_m: float | None = None,
                 scene: str | None = None, scene_params: tuple[tuple[str, str], ...] = (),
                 tool: str | None = None, noslip: bool | None = None) -> Compiler:
    """A ``Compiler`` that has compiled ``text`` with the overrides applied (``robot``,
    ``k_env_N_m``, ``scene``, ``scene_params``, ``tool``, ``noslip``: the arm of
    ``--robot``, the stiffness of ``--k-env``, the scene, its parameters, the tool and
    the static friction of ``--scene``, ``--scene-param``, ``--tool``, ``--noslip``, as
    ``Compiler`` takes them)."""
    from cosmos_lang.language.compiler import Compiler
    from cosmos_lang.language.parser import parse

    plant: dict[str, Any] = {"scene": scene, "scene_params": tuple(scene_params),
                             "tool": tool, "noslip": noslip}
    c = Compiler(file, sensor=sensor, robot=robot, k_env_N_m=k_env_N_m, **plant)
    if not overrides:
        c.compile(text)
        return c
    script = apply_overrides(parse(text, file), overrides, option=option, sensor=sensor,
                             robot=robot, plant=plant)
    c.compile_script(script)
    return c


__all__ = ["ParamError", "apply_overrides", "compile_with", "parse_assignment",
           "script_values", "suggest", "top_level_lets"]

"""The scene and the tool the run will have, once a pass has read the setup: the options
over the script's ``scene`` and ``tool`` (``--scene`` replaces the statement, its
parameters included; ``--scene-param`` sets one over the scene in effect; ``--tool``),
and what needs all of them at once:

- the options' parameters, each a parameter of the scene in effect, in its unit and
  range (``runtime.scenes.Parameter``): an error naming the option;
- a tool wider than the scene's hole: a warning (it can press on the block, not enter);
- the scene clear of the arm at home, and the tool starting in the air: the plant's own
  verdict without a simulator here (``runtime.scenes.clearance``, cached), an error at the
  ``scene`` statement — what ``cosmos run`` would refuse, ``cosmos check`` refuses.

The run's scene, parameters and tool are then the setup's (``Setup.scene``,
``scene_params``, ``tool``): the listing shows them and the session builds the plant
from them. And whether the contact holds a moment (``carries_moment``): the torque
statements' warning.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from cosmos_lang.language import syntax as S  # noqa: N812 - short, like the paper's symbols
from cosmos_lang.language import units as U  # noqa: N812
from cosmos_lang.language.check.evaluate import Env, Evaluator
from cosmos_lang.language.check.state import Pass, StatementError, did_you_mean, fail
from cosmos_lang.language.errors import Span, error, warning
from runtime import scenes
from runtime.instructions import Setup
from runtime.knobs import friction_noslip
from runtime.scenes import clearance
from runtime.sensors import DEFAULT_TOOL, TOOL_ENDS, tool_end, tool_spec

DEFAULT = (scenes.DEFAULT_SCENE, (), DEFAULT_TOOL)
"""Today's scene and tool: clear of every arm (tested; a user's arm: its build checks it),
so its placement is never asked about."""


class SceneChecks:
    """The checks at the end of a pass (``finish``) and the moment rule (``carries``)."""

    def __init__(self, p: Pass, ev: Evaluator) -> None:
        self.p = p
        self.ev = ev

    # --- the run's scene and tool -------------------------------------------------------

    def finish(self) -> None:
        """The options over the setup, the tool's fit and the placement (module docstring);
        the pass's setup becomes the run's."""
        p = self.p
        try:
            setup = self._with_options(p.state.setup)
        except StatementError as f:
            if f.diagnostic is not None:
                p.diags.append(f.diagnostic)
            return
        p.state.setup = setup
        if p.failed("scene") or p.failed("tool"):
            return  # what follows would only follow from a default
        scene = scenes.get(setup.scene, dict(setup.scene_params))
        self._fit(scene, setup)
        self._placement(scene, setup)

    def _options_words(self) -> str:
        o = self.p.plant
        words = ([f"--scene {o.scene}"] if o.scene is not None else []) + [
            f"--scene-param {k}={v}" for k, v in o.scene_params] + (
            [f"--tool {o.tool}"] if o.tool is not None else [])
        return " ".join(words)

    def _with_options(self, setup: Setup) -> Setup:
        o = self.p.plant
        name, values = setup.scene, dict(setup.scene_params)
        at = self.p.state.scene_span  # where the scene in effect was chosen
        if o.scene is not None:
            at = None
            name = o.scene
            where = f"--scene {o.scene}"
            if name not in scenes.names() and not scenes.is_file(name):
                hint = did_you_mean(name, scenes.names())
                raise fail(f"{where}: unknown scene '{name}' (choose "
                           f"{', '.join(scenes.names())}, or a .toml scene file)"
                           + (f"; {hint}" if hint else ""), None)
            if scenes.is_file(name):
                name = str(Path(name).expanduser())
            values = {}
            try:
                scenes.get(name)
            except scenes.SceneError as e:
                raise fail(f"{where}: {e}", None) from None
        for key, text in o.scene_params:
            values[key] = self._option_value(name, key, text, at)
        if o.tool is not None and o.tool not in TOOL_ENDS:
            hint = did_you_mean(o.tool, TOOL_ENDS)
            raise fail(f"--tool {o.tool}: unknown tool (choose {', '.join(TOOL_ENDS)})"
                       + (f"; {hint}" if hint else ""), None)
        return replace(setup, scene=name, scene_params=tuple(values.items()), tool=self.p.tool)

    def _option_value(self, scene: str, key: str, text: str, at: Span | None) -> float:
        """``--scene-param KEY=TEXT``: the SI value of a parameter of ``scene``, written as
        the language writes it (``2mm``), in its dimension and range."""
        where = f"--scene-param {key}={text}"
        kind = scenes.BUILTIN.get(scene)
        if kind is None:
            raise fail(f"{where}: a scene file takes no parameters ({scene})", at)
        known = {q.name: q for q in kind.parameters}
        q = known.get(key)
        if q is None:
            hint = did_you_mean(key, known)
            raise fail(f"{where}: scene {scene} has no parameter '{key}' (its parameters: "
                       f"{', '.join(known) or 'none'})" + (f"; {hint}" if hint else ""), at)
        dim = U.LENGTH if q.dimension == "length" else U.ANGLE
        v = self._evaluate(text, dim, where, at, (key, q.unit))
        if (why := q.outside(v)) is not None:
            raise fail(f"{where}: scene {scene}: parameter {why}", at, f"{q.name}: {q.doc}")
        return v

    def _evaluate(self, text: str, dim: U.Dim, where: str, at: Span | None,
                  key_unit: tuple[str, str]) -> float:
        """A value written outside the script, read and checked as the script's would be
        (a quantity with its unit; no names); ``key_unit``: the parameter's name and unit,
        for the hints."""
        key, unit = key_unit
        from cosmos_lang.language.parser import parse_partial

        script, diags = parse_partial(f"let value = {text}\n", where)
        found = script.statements if script is not None else ()
        stmt = found[0] if len(found) == 1 else None
        if diags or not isinstance(stmt, S.LetStmt):
            raise fail(f"{where}: {text!r} is not a value of the language (a quantity with its "
                       f"unit)", at, f"e.g. --scene-param {key}=2{unit}")
        length_unit = self.p.state.length_unit
        try:
            return self.ev.need(stmt.value, dim, Env({}), "")
        except StatementError as f:
            d = f.diagnostic
            words = d.message if d is not None else "not a value"
            hint = d.hint if d is not None else None
            if "bare number" in words:
                hint = f"give its unit: --scene-param {key}={text}{unit}"
            raise fail(f"{where}: {words}", at, hint) from None
        finally:
            self.p.state.length_unit = length_unit

    def _fit(self, scene: scenes.Scene, setup: Setup) -> None:
        """A warning where the tool's end is no narrower than a hole of the scene."""
        if not scene.holes:
            return
        end = tool_end(setup.tool)
        width = 2.0 * (end.radius_m if end.flat else tool_spec(self.p.sensor).tip_radius_m)
        what = f"the {end.name} tool" if end.flat else f"the round tip ({self.p.sensor.value})"
        for h in scene.holes:
            if h.diameter_m <= width + 1e-12:
                at = self.p.state.tool_span or self.p.state.scene_span
                self.p.of["scene"].append(warning(
                    f"{what} is {width * 1e3:.4g} mm across, no narrower than the hole "
                    f"({h.diameter_m * 1e3:.4g} mm): it can press on the block but not enter",
                    at, "for insertion use 'tool peg' (9.8 mm) in a hole over 9.8 mm"))
                return

    def _placement(self, scene: scenes.Scene, setup: Setup) -> None:
        """The plant's refusal of the scene for this arm, sensor and tool, as an error."""
        p = self.p
        params = tuple(setup.scene_params)
        if (setup.scene, params, setup.tool) == DEFAULT or p.failed("robot"):
            return
        robot = p.robot_override or setup.robot
        key = (robot, p.sensor, setup.scene, params, setup.tool)
        if p.state.placed == key:
            return
        why = clearance.refusal(p.arm, robot, p.sensor.value, scene, setup.scene, params,
                                setup.tool)
        p.state.placed = key
        if why is None:
            return
        spans = [sp for sp in (p.state.scene_span, p.state.tool_span) if sp is not None]
        at = max(spans, key=lambda sp: (sp.line, sp.column)) if spans else None
        words = self._options_words()
        p.diags.append(error(f"{words}: {why}" if at is None and words else why, at))

    # --- the moment rule ----------------------------------------------------------------

    def carries(self, axis: int) -> tuple[bool, str]:
        """Whether the contact made so far holds a moment about the torque axis ``axis``
        (3, 4, 5: rx, ry, rz in the torque frame, compared with the contact's axes in the
        force frame: the two frames taken as aligned), and why not. A flat end (peg, face)
        pressed on a surface holds a moment about the axes tangent to it, up to the normal
        force × its radius (the contact point moves to the rim: docs/scenes.md); about the
        contact's normal only by torsional friction (condim 4), which needs static friction
        (``friction_noslip``). A round tip holds neither: it touches at a point."""
        p = self.p
        contact = p.state.contact
        if not contact:
            return False, "no contact was made, so nothing touches the tool"
        end = tool_end(p.tool)
        if not end.flat:
            return False, "the tool touches the surface at a point, which carries no moment"
        if any(i != axis - 3 for i in contact):
            return True, ""
        setup = p.state.setup
        scene = p.plant.scene or setup.scene
        if end.condim == 4 and friction_noslip(p.plant.noslip, scene):
            return True, ""
        return False, (f"about the contact's normal the {end.name} holds a moment only by "
                       "torsional friction, which needs static friction (--noslip on)")

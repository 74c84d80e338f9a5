"""Program → a readable listing (``cosmos compile``) or JSON (``cosmos compile --json``).

Set-points are printed in SI with the script's own units beside them.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

import numpy as np

from cosmos_lang.language.units import UNITS
from runtime import scenes
from runtime.instructions import (
    AXES,
    Approach,
    AxisMode,
    Condition,
    FrameRule,
    Hold,
    Instruction,
    MoveAbsolute,
    MoveJoints,
    MoveRelative,
    Program,
    Quantity,
    Setup,
    Spiral,
    Termination,
)
from runtime.rates import DEFAULT_SERVO_RATE_HZ
from runtime.robots import DEFAULT_ROBOT
from runtime.sensors import DEFAULT_TOOL

_TORQUE_UNIT = {"oz": "oz*in", "lb": "in*lb", "N": "N*m"}
"""The torque unit that goes with the script's force unit (for ``until torque``)."""


def servo_rate_hz(program: Program) -> float:
    """The servo rate the program's setup asks for (the run-time's default if none)."""
    return program.setup.servo_rate_hz or DEFAULT_SERVO_RATE_HZ


def ticks(duration_s: float, rate_hz: float) -> int:
    """Whole servo ticks a duration runs for: rounded to the nearest, at least one
    (runtime/decoder/termination.py applies the same rule)."""
    return max(1, round(duration_s * rate_hz))


def condition_quantity(cond: Condition) -> str:
    """"force", "torque", "position" or "moved": a force condition about a rotation axis
    is a torque (the instruction set has one FORCE quantity for the 6-vector F_s)."""
    q = cond.quantity
    if q is Quantity.FORCE and np.any(np.asarray(cond.direction)[3:]):
        return "torque"
    return str(q.value)


def _g(x: float) -> str:
    return "0" if abs(x) < 1e-12 else f"{x:.6g}"


def _vec(v: tuple[float, ...] | np.ndarray) -> str:
    return "(" + ", ".join(_g(float(x)) for x in v) + ")"


def _user(value_si: float, unit: tuple[str, float]) -> str:
    name, size = unit
    return f"{_g(value_si / size)} {name}"


def _motion_text(m: object, program: Program) -> str:
    lu = program.length_unit
    if isinstance(m, Hold):
        return "hold"
    if isinstance(m, MoveRelative):
        lin = np.asarray(m.delta[:3])
        text = f"relative {_vec(m.delta)} m, rad"
        if np.any(lin) and lu[0] != "m":
            text += f" [{_vec(lin / lu[1])} {lu[0]}]"
        if m.speed_m_s is not None:
            text += f" at {_g(m.speed_m_s)} m/s"
            text += f" [{_user(m.speed_m_s, lu)}/s]" if lu[0] != "m" else ""
        if m.duration_s is not None:
            text += f" in {_g(m.duration_s)} s"
        return text
    if isinstance(m, MoveAbsolute):
        p = np.asarray(m.position_m)
        text = f"to {_vec(p)} m" + (f" [{_vec(p / lu[1])} {lu[0]}]" if lu[0] != "m" else "")
        if m.orientation_rpy_rad is not None:
            text += f" orient rpy {_vec(m.orientation_rpy_rad)} rad"
        if m.speed_m_s is not None:
            text += f" at {_g(m.speed_m_s)} m/s"
        if m.duration_s is not None:
            text += f" in {_g(m.duration_s)} s"
        return text
    if isinstance(m, MoveJoints):
        deg = np.degrees(np.asarray(m.q_rad))
        text = f"joints {_vec(m.q_rad)} rad [{_vec(deg)} deg]"
        return text + (f" in {_g(m.duration_s)} s" if m.duration_s is not None else "")
    if isinstance(m, Approach):
        v = np.asarray(m.velocity_m_s)
        user = f" [{_vec(v / lu[1])} {lu[0]}/s]" if lu[0] != "m" else ""
        return f"approach v = {_vec(v)} m/s{user}"
    if isinstance(m, Spiral):
        turns = m.radius_m / m.pitch_m
        return (f"spiral to radius {_g(m.radius_m)} m, pitch {_g(m.pitch_m)} m "
                f"({_g(turns)} turns) at {_g(m.speed_m_s)} m/s in the plane of "
                f"{_vec(m.u)} and {_vec(m.v)}; a fault if complete with no condition met")
    return repr(m)  # pragma: no cover


def _duration_text(duration_s: float, program: Program) -> str:
    """What runs (whole servo ticks), and the written value beside it if different."""
    rate = servo_rate_hz(program)
    n = ticks(duration_s, rate)
    text = f"after {_g(n / rate)} s ({n} tick{'' if n == 1 else 's'} at {_g(rate)} Hz"
    if abs(n / rate - duration_s) > 1e-12:
        text += f"; written {_g(duration_s)} s"
    return text + ")"


def _termination_text(t: Termination, program: Program) -> list[str]:
    fu, lu = program.force_unit, program.length_unit
    out: list[str] = []
    if t.duration_s is not None:
        out.append(_duration_text(t.duration_s, program))
    if t.on_reached:
        out.append("when the motion is complete")
    if t.contact is not None:
        c = t.contact
        out.append(
            f"on contact: force along {_vec(c.direction)} > {_g(c.threshold_N)} N "
            f"[{_user(c.threshold_N, fu)}]; fault after {_g(c.travel_m)} m "
            f"[{_user(c.travel_m, lu)}] without contact"
        )
    if t.on_settled:
        out.append("when settled")
    for cond in t.until:
        q = condition_quantity(cond)
        rot = bool(np.any(np.asarray(cond.direction)[3:]))
        si, unit = {"force": ("N", fu), "position": ("m", lu),
                    "moved": ("rad", ("deg", UNITS["deg"].to_si)) if rot else ("m", lu),
                    "torque": ("N*m", (_TORQUE_UNIT.get(fu[0], "N*m"), 1.0))}[q]  # fmt: skip
        if q == "torque":
            unit = (unit[0], UNITS[unit[0]].to_si)
        out.append(
            f"when {q} · {_vec(cond.direction)} {cond.op} {_g(cond.value)} "
            f"{si} [{_user(cond.value, unit)}]"
        )
    if t.timeout_s is not None:
        what = "fault" if t.timeout_is_fault else "end"
        out.append(f"timeout {_g(t.timeout_s)} s ({what})")
    return out or ["immediately"]


def scene_words(setup: Setup) -> str:
    """``scene hole (dx 2 mm, dy -1 mm); tool peg; ``: the header's words for a scene or
    a tool other than the default (the table, the round tip), empty for those (as the
    default arm is left out)."""
    out = ""
    if setup.scene != scenes.DEFAULT_SCENE or setup.scene_params:
        out += f"scene {setup.scene}"
        if setup.scene_params:
            out += " (" + ", ".join(_param_text(setup.scene, k, v)
                                    for k, v in setup.scene_params) + ")"
        out += "; "
    if setup.tool != DEFAULT_TOOL:
        out += f"tool {setup.tool}; "
    return out


def scene_record(setup: Setup) -> dict[str, Any] | None:
    """The scene and the tool as plain data (``name``, ``parameters`` {name: SI value},
    ``tool``), or None for the default ones."""
    if not scene_words(setup):
        return None
    return {"name": setup.scene, "parameters": dict(setup.scene_params), "tool": setup.tool}


def _param_text(scene: str, name: str, v_si: float) -> str:
    """A parameter's value in its own unit (``dx 2 mm``)."""
    kind = scenes.BUILTIN.get(scene)
    q = next((p for p in kind.parameters if p.name == name), None) if kind else None
    if q is None:
        return f"{name} {_g(v_si)}"
    return f"{name} {_g(v_si / q.si_per_unit)} {q.unit}"


def _modes_text(ins: Instruction) -> str:
    parts = []
    for mode in AxisMode:
        axes = ins.spec.axes_with(mode)
        parts.append(f"{mode.value}: {' '.join(axes) if axes else '-'}")
    return "   ".join(parts)


def render_text(program: Program) -> str:
    """The listing: one block per instruction."""
    s = program.setup
    rates = (
        f"servo {_g(s.servo_rate_hz) + ' Hz' if s.servo_rate_hz else 'default'}, "
        f"dynamics {_g(s.dynamics_rate_hz) + ' Hz' if s.dynamics_rate_hz else 'default'}"
    )
    n = len(program.instructions)
    lines = [
        f"{program.file}: {n} instruction{'' if n == 1 else 's'}; sensor {s.sensor.value}; "
        + (f"robot {s.robot}; " if s.robot != DEFAULT_ROBOT else "") + scene_words(s) +
        f"rates {rates}; units {program.force_unit[0]}, {program.length_unit[0]}"
    ]
    fu = program.force_unit
    for k, ins in enumerate(program.instructions, start=1):
        src = ins.source
        lines.append("")
        lines.append(f"[{k}] line {src.line}: {ins.kind.value}, phase {ins.phase.value}"
                     f"    | {src.text}")  # fmt: skip
        if src.via:
            lines.append(f"    via         {src.via}")
        lines.append(f"    task axes   {_modes_text(ins)}")
        if not np.allclose(ins.spec.S_f, np.eye(3)):
            lines.append(f"    force frame S_f = {_vec(np.asarray(ins.spec.S_f).reshape(-1))}")
        if not np.allclose(ins.spec.S_tau, np.eye(3)):
            lines.append(f"    torque frame S_tau = {_vec(np.asarray(ins.spec.S_tau).reshape(-1))}")
        if ins.follow is not None:
            for which, fol in (("force", ins.follow.force), ("torque", ins.follow.torque)):
                if fol is not None:
                    lines.append(f"    {which} frame follows {_FOLLOWS[fol.rule]}, at most "
                                 f"{_g(float(np.degrees(fol.max_rate_rad_s)))} deg/s "
                                 "(updated at the dynamics rate)")
        F = np.asarray(ins.force_desired)
        if np.any(F):
            user = f" [{_vec(F[:3] / fu[1])} {fu[0]}]" if np.any(F[:3]) and fu[0] != "N" else ""
            lines.append(f"    F_d (base)  {_vec(F)} N, N*m{user}")
        lines.append(f"    motion      {_motion_text(ins.motion, program)}")
        lines.append(f"    ends        {'; or '.join(_termination_text(ins.termination, program))}")
        g = {k2: v for k2, v in vars(ins.gains).items() if v is not None}
        if g:
            lines.append("    gains       " + " ".join(
                f"{k2}={v if isinstance(v, str) else _g(v)}" for k2, v in g.items()))
        if ins.posture_rad is not None:
            deg = np.degrees(np.asarray(ins.posture_rad))
            lines.append(f"    posture     {_vec(ins.posture_rad)} rad [{_vec(deg)} deg]")
        lim = ins.limits
        if lim.force_N is not None or lim.speed_m_s is not None or lim.torque_Nm is not None:
            parts = []
            if lim.force_N is not None:
                parts.append(f"force {_g(lim.force_N)} N [{_user(lim.force_N, fu)}]")
            if lim.torque_Nm is not None:
                parts.append(f"torque {_g(lim.torque_Nm)} N*m")
            if lim.speed_m_s is not None:
                parts.append(f"speed {_g(lim.speed_m_s)} m/s")
            lines.append("    limits      " + ", ".join(parts))
    return "\n".join(lines) + "\n"


_FOLLOWS = {
    FrameRule.TOOL: "the tool (S = Rᵀ)",
    FrameRule.NORMAL: "the contact normal (z from the sensed force, the friction along the "
                      "sliding velocity removed)",
    FrameRule.MOTION: "the motion (x along the direction of travel orthogonal to z)",
}
"""How the listing says what a frame follows."""


def _plain(x: object) -> Any:
    if isinstance(x, float | int | str | bool) or x is None:
        return x
    if isinstance(x, tuple | list):
        return [_plain(v) for v in x]
    if isinstance(x, Enum):
        return x.value
    if hasattr(x, "__dataclass_fields__"):
        d = {k: _plain(getattr(x, k)) for k in x.__dataclass_fields__}
        return {"type": type(x).__name__, **d}
    return repr(x)  # pragma: no cover


def instruction_dict(ins: Instruction, rate_hz: float = DEFAULT_SERVO_RATE_HZ
                     ) -> dict[str, Any]:  # fmt: skip
    """One instruction as JSON; ``rate_hz``: the servo rate (durations run in its ticks).
    One meaning per name: ``duration_run_s`` is what runs (whole servo ticks for a
    ``for``/``wait`` duration, ``duration_ticks`` of them; a timed move's ``in T``), every
    ``duration_s`` (the termination's, the motion's) and ``duration_written_s`` the
    script's value, as in the instruction set."""
    t = ins.termination
    run = written = t.duration_s
    n_ticks = None
    if run is not None:
        n_ticks = ticks(run, rate_hz)
        run = n_ticks / rate_hz
    m = ins.motion
    if run is None and isinstance(m, MoveRelative | MoveAbsolute | MoveJoints):
        run = written = m.duration_s
    termination = _plain(t)
    for c, d in zip(t.until, termination["until"], strict=True):
        d["quantity"] = condition_quantity(c)
    out = {
        "line": ins.source.line,
        "column": ins.source.column,
        "text": ins.source.text,
        "via": ins.source.via,
        "kind": ins.kind.value,
        "phase": ins.phase.value,
        "modes": {a: md.value for a, md in zip(AXES, ins.spec.modes, strict=True)},
        "S_f": [list(r) for r in ins.spec.S_f],
        "S_tau": [list(r) for r in ins.spec.S_tau],
        "omega": ins.spec.Omega.tolist(),
        "omega_tilde": ins.spec.Omega_tilde.tolist(),
        "force_desired": list(ins.force_desired),
        "duration_run_s": run,
        "duration_written_s": written,
        "duration_ticks": n_ticks,
        "motion": _plain(m),
        "termination": termination,
        "gains": _plain(ins.gains),
        "limits": _plain(ins.limits),
        "posture_rad": _plain(ins.posture_rad),
    }
    if ins.follow is not None:  # only then: the listings of fixed frames are unchanged
        out["follow"] = {
            which: None if fol is None else {
                "rule": fol.rule.value, "max_rate_rad_s": fol.max_rate_rad_s,
                "max_rate_deg_s": float(np.degrees(fol.max_rate_rad_s))}
            for which, fol in (("force", ins.follow.force), ("torque", ins.follow.torque))}
    return out


def to_json(program: Program) -> list[dict[str, Any]]:
    """The JSON listing: one object per instruction (see docs/language.md); with a scene
    or a tool other than the default, each carries it (``scene``: ``scene_record``)."""
    rate = servo_rate_hz(program)
    out = [instruction_dict(i, rate) for i in program.instructions]
    scene = scene_record(program.setup)
    if scene is not None:
        for d in out:
            d["scene"] = scene
    return out

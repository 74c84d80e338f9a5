"""Program → a readable listing (``cosmos compile``) or JSON (``cosmos compile --json``).

Set-points are printed in SI with the script's own units beside them.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

import numpy as np

from runtime.instructions import (
    AXES,
    Approach,
    AxisMode,
    Hold,
    Instruction,
    MoveAbsolute,
    MoveJoints,
    MoveRelative,
    Program,
    Termination,
)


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
    return repr(m)  # pragma: no cover


def _termination_text(t: Termination, program: Program) -> list[str]:
    fu, lu = program.force_unit, program.length_unit
    out: list[str] = []
    if t.duration_s is not None:
        out.append(f"after {_g(t.duration_s)} s")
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
        force = cond.quantity.value == "force"
        unit = fu if force else lu
        out.append(
            f"when {cond.quantity.value} · {_vec(cond.direction)} {cond.op} {_g(cond.value)} "
            f"{'N' if force else 'm'} [{_user(cond.value, unit)}]"
        )
    if t.timeout_s is not None:
        what = "fault" if t.timeout_is_fault else "end"
        out.append(f"timeout {_g(t.timeout_s)} s ({what})")
    return out or ["immediately"]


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
        F = np.asarray(ins.force_desired)
        if np.any(F):
            user = f" [{_vec(F[:3] / fu[1])} {fu[0]}]" if np.any(F[:3]) and fu[0] != "N" else ""
            lines.append(f"    F_d (base)  {_vec(F)} N, N*m{user}")
        lines.append(f"    motion      {_motion_text(ins.motion, program)}")
        lines.append(f"    ends        {'; or '.join(_termination_text(ins.termination, program))}")
        g = {k2: v for k2, v in vars(ins.gains).items() if v is not None}
        if g:
            lines.append("    gains       " + " ".join(f"{k2}={_g(v)}" for k2, v in g.items()))
        lim = ins.limits
        if lim.force_N is not None or lim.speed_m_s is not None:
            parts = []
            if lim.force_N is not None:
                parts.append(f"force {_g(lim.force_N)} N [{_user(lim.force_N, fu)}]")
            if lim.speed_m_s is not None:
                parts.append(f"speed {_g(lim.speed_m_s)} m/s")
            lines.append("    limits      " + ", ".join(parts))
    return "\n".join(lines) + "\n"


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


def instruction_dict(ins: Instruction) -> dict[str, Any]:
    t = ins.termination
    duration = t.duration_s
    m = ins.motion
    if duration is None and isinstance(m, MoveRelative | MoveAbsolute | MoveJoints):
        duration = m.duration_s
    return {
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
        "duration_s": duration,
        "motion": _plain(m),
        "termination": _plain(t),
        "gains": _plain(ins.gains),
        "limits": _plain(ins.limits),
    }


def to_json(program: Program) -> list[dict[str, Any]]:
    """The JSON listing: one object per instruction (see docs/language.md)."""
    return [instruction_dict(i) for i in program.instructions]

"""The ``Decoder``: the Simulation's ``Driver``, instruction by instruction, tick by tick.

Every servo tick the loop calls ``tick(host)``; the decoder

1. checks the running instruction's termination on this tick's measurements
   (``runtime.decoder.termination``);
2. if it ended, reports it (``Outcome``) and starts the next one in the same tick: the
   hold pose and plan (``runtime.decoder.motion``), the gains, the desired force and its
   takeover (``runtime.decoder.force``), then ``servo.set_task``;
3. writes this tick's desired force (a ramp, a holding force) and set-point x_d, R_d,
   v_d, a_d (base frame; the servo keeps only their Ω part).

Decoder-level faults (no contact within the travel, contact lost, timeout, a plan that
cannot be followed) are raised as ``runtime.errors.Fault``; the loop performs the safe
stop. What the decoder reads and calls on the loop is ``runtime.decoder.host.DecoderHost``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from runtime.decoder.force import ForceSchedule, ForceState, Previous
from runtime.decoder.frames import FrameTracker, turn6
from runtime.decoder.host import DecoderHost
from runtime.decoder.motion import Motion, MotionState
from runtime.decoder.report import Ending, OnInstruction, Outcome
from runtime.decoder.settings import DecoderSettings
from runtime.decoder.termination import Termination, TermState
from runtime.errors import Fault
from runtime.gains import ResolvedGains
from runtime.instructions import (
    AxisMode,
    Gains,
    Hold,
    Instruction,
    Limits,
    MoveAbsolute,
    MoveJoints,
    MoveRelative,
    Source,
    Spec,
)
from runtime.trajectory import TrajectoryError, matrix_to_rotvec


def is_settling_move(instr: Instruction) -> bool:
    """A settling move: a free-space move to a target (``move``, ``move to``, ``move
    joints``, ``home``) with no force or free axis, no contact guard and no ``until``. It
    runs its own motion loop with the motion integral and the joints' friction fed forward,
    and is reached within the fine tolerance (``runtime.rules.ReachRule``; docs/decoder.md,
    "Settling moves"). A move with force or free axes keeps the hold gains: its force axes
    are left to the force loop."""
    term = instr.termination
    return (isinstance(instr.motion, MoveRelative | MoveAbsolute | MoveJoints)
            and term.contact is None and not term.until and not instr.spec.has_force_axes)


@dataclass(frozen=True)
class Settle:
    """The settling move the position axes hold (``Servo.settling_key``): a hold with the
    same spec and the same user gains goes on settling it, with its gains and integral."""

    spec: Spec
    user_gains: Gains
    gains: ResolvedGains


@dataclass
class _Running:
    """The running instruction: which it is, its gains, its tick count, and the state
    of each concern."""

    index: int
    instr: Instruction
    """As compiled (what the outcome reports)."""
    live: Instruction
    """As it runs: ``instr`` itself, or, in a frame that follows the task, re-expressed in
    the frames running now (``runtime.decoder.frames``)."""
    start_s: float
    gains: ResolvedGains
    motion: MotionState
    force: ForceState
    term: TermState
    k: int = 0
    """Ticks it has run."""


class Decoder:
    """Drives the servo through ``instructions``, tick by tick (the Driver protocol).

    ``on_instruction(instruction, outcome)`` is called as each instruction ends.
    ``outcomes`` collects them. The commanded pose persists across instructions
    (``commanded_pose``) so holds do not drift.
    """

    def __init__(
        self,
        instructions: Sequence[Instruction],
        *,
        on_instruction: OnInstruction | None = None,
        settings: DecoderSettings | None = None,
    ) -> None:
        self.instructions: tuple[Instruction, ...] = tuple(instructions)
        self.on_instruction = on_instruction
        self.settings = s = settings or DecoderSettings()
        self.current_source: Source | None = None
        self.outcomes: list[Outcome] = []
        self.motion = Motion(s)
        self.force = ForceSchedule(s)
        self.termination = Termination(s)
        self.frames = FrameTracker(s.frames)
        self.previous = Previous(spec=None, phase=None, ending=None, gains=None)
        """What the instruction before the next one left (``begin``: the servo's task)."""
        self._next = 0
        self._running: _Running | None = None
        self._continues = False
        self._settle: Settle | None = None
        """The settling move the position axes hold (None: none)."""

    def continue_with(self, instructions: Sequence[Instruction], *,
                      on_instruction: OnInstruction | None = None) -> None:
        """The next run drives ``instructions`` on from where this decoder's last run
        finished, as one run of all of them would: what the last instruction left for the
        next (its specification, phase, ending and gains; the commanded pose; a takeover
        ramp cut short; the contact's direction and whether it holds) is kept, not
        re-derived from the servo at ``begin``. The REPL runs one statement at a time so;
        the loop's run must continue too (``ServoLoop.run(continues=True)``). Only after
        a run that finished every instruction (ValueError otherwise: one a fault or the
        time limit stopped has no ending to continue from)."""
        if self._running is not None or self._next < len(self.instructions):
            raise ValueError("the decoder's last run did not finish its instructions")
        self.instructions = tuple(instructions)
        self.on_instruction = on_instruction
        self._next = 0
        self._continues = True

    # --- Driver protocol -----------------------------------------------------------

    def begin(self, host: DecoderHost) -> None:
        """Called once before the first tick of a run (after ``continue_with``: the state
        between instructions is kept)."""
        self._next = 0
        self._running = None
        self.outcomes = []
        self.current_source = self.instructions[0].source if self.instructions else None
        if self._continues:
            self._continues = False
            return
        # The Simulation persists across runs (the REPL): what its servo was last told
        # is the previous commanded pose, specification, phase and gains, so a hold
        # continues exactly and an impact ending one run hands over smoothly to the next.
        servo = host.servo
        self.previous = Previous(spec=servo.spec, phase=servo.phase, ending=None,
                                 gains=servo.gains)
        # ... and a settling move it still holds (the REPL's previous statement), unless a
        # reset or a safe stop has set it other gains since.
        key = servo.settling_key
        self._settle = key if (isinstance(key, Settle) and key.spec == servo.spec
                               and key.gains == servo.gains) else None
        self.motion.begin(host)
        self.force.begin(host)
        self.termination.begin(host)
        self.frames.begin(host)

    def tick(self, host: DecoderHost) -> bool:
        """One servo tick: termination, next instruction, set-point. False when done."""
        r = self._running
        if r is None:
            if self._next >= len(self.instructions):
                return False
            r = self._start(host)
        else:
            if r.instr.follow is not None:
                self._follow(host, r)
            ending = self.termination.check(host, r.live, r.k, r.motion, r.force, r.term)
            if ending is not None:
                self._finish(host, r, ending)
                if self._next >= len(self.instructions):
                    self._running = None
                    return False
                r = self._start(host)
        self.force.tick(host, r.live, r.force, r.k, r.gains)
        self.motion.sample(host, r.motion, r.k)
        r.k += 1
        return True

    @property
    def follows_task_frames(self) -> bool:
        """Some instruction has a frame that follows the task (the loop then traces the
        frames: ``runtime.trace.FRAME_COLUMNS``)."""
        return any(i.follow is not None for i in self.instructions)

    @property
    def current_limits(self) -> Limits | None:
        """The running instruction's limits (the Simulation checks ``force_N``)."""
        return None if self._running is None else self._running.instr.limits

    @property
    def commanded_pose(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The pose the position-controlled axes were last commanded to (x (3,), R (3,3))."""
        m = self.motion
        if m.x_cmd is None or m.R_cmd is None:
            return None
        return m.x_cmd.copy(), m.R_cmd.copy()

    def hold_pose(
        self, spec: Spec, x_meas: np.ndarray, R_meas: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The HOLD pose the next instruction, with ``spec``, starts from
        (``Motion.hold_pose``)."""
        return self.motion.hold_pose(self.previous.spec, spec, x_meas, R_meas)

    # --- an instruction starts and ends ---------------------------------------------

    def _start(self, host: DecoderHost) -> _Running:
        s = self.settings
        idx = self._next
        compiled = self.instructions[idx]
        self._next += 1
        self.current_source = compiled.source
        t0 = float(host.t_s)
        prev = self.previous
        instr = self.frames.start(host, compiled)  # its frames as they run
        try:
            motion = self.motion.start(host, instr, prev.spec)
        except TrajectoryError as e:
            raise Fault("trajectory", str(e), instr.source, t0) from e
        # A settling move, or a hold that goes on settling one (same spec, same user gains:
        # its gains and its motion integral carry on).
        held = self._settle
        continues = (held is not None and isinstance(instr.motion, Hold)
                     and held.spec == instr.spec and held.user_gains == instr.gains)
        settling = continues or is_settling_move(instr)
        if continues:
            assert held is not None
            gains = held.gains
        else:
            gains = host.resolve_gains(instr.gains, instr.spec, settling=settling)
        self._settle = Settle(instr.spec, instr.gains, gains) if settling else None
        n_axes = sum(mo is not AxisMode.POSITION for mo in instr.spec.modes)  # force, free
        allowance_s = s.reach_allowance_s(gains.kp_pos, gains.kp_ori, settling=settling)
        term = self.termination.start(instr, prev.ending, n_axes, allowance_s, t0,
                                      settling=settling, contact_dir=self.force.contact_dir,
                                      F_s=host.F_s)
        self.termination.mark_start(host, instr, term)
        force = self.force.start(host, instr, gains, prev, term.n_duration)
        servo = host.servo
        try:  # the instruction's null-space posture (None: the arm's home)
            servo.set_posture(instr.posture_rad)
        except ValueError as e:  # a posture of the wrong length for this arm
            raise Fault("trajectory", str(e), instr.source, host.t_s) from e
        self.force.take_over(host, instr, force, gains, prev)
        if not continues:
            servo.reset_motion_integral()  # the motion integral starts afresh
        servo.set_settling(settling, self._settle)
        servo.set_task(instr.spec, instr.phase, force.F_d.copy(), gains)
        r = _Running(index=idx, instr=compiled, live=instr, start_s=t0, gains=gains,
                     motion=motion, force=force, term=term)
        self._running = r
        return r

    def _follow(self, host: DecoderHost, r: _Running) -> None:
        """A slow-level update in a frame that follows the task: the frames turned
        (``FrameTracker.update``), and with them the live instruction, the force axes and
        desired force, the contact guard's direction, the set-point (re-anchored), the
        gains once the frames have turned far enough from those they were designed for,
        and the servo's task (``set_frames``: nothing restarts)."""
        fr = self.frames
        if not fr.due(host):
            return
        live = fr.update(host, r.instr)
        if live is None:
            return
        old = r.live.spec
        Q = turn6(np.asarray(live.spec.S_f), np.asarray(live.spec.S_tau),
                  np.asarray(old.S_f), np.asarray(old.S_tau))
        r.live = live
        self.force.turn(r.force, Q, live.spec)
        self.termination.turn(r.term, Q)
        self.motion.turn(host, r.motion, live.spec)
        if fr.redesign_due():
            r.gains = host.resolve_gains(live.gains, live.spec)
            fr.designed()
        host.servo.set_frames(live.spec, r.force.F_d.copy(), r.gains)

    def _finish(self, host: DecoderHost, r: _Running, ending: Ending) -> None:
        instr, k = r.live, r.k
        sp = host.setpoint
        x = host.servo.x
        Om = instr.spec.Omega
        err = float(np.linalg.norm(Om[:3, :3] @ (np.asarray(sp.x_d) - x)))
        err_rad = float(np.linalg.norm(Om[3:, 3:] @ matrix_to_rotvec(
            np.asarray(sp.R_d) @ host.servo.R.T)))
        F_s = host.F_s
        self.motion.finish(host, r.motion)
        self.previous = Previous(spec=instr.spec, phase=instr.phase, ending=ending,
                                 gains=r.gains)
        self.force.finish(instr, r.force, k, ending, r.term.contact_dir)
        self.termination.finish(ending)
        t = r.term
        out = Outcome(
            index=r.index, instruction=r.instr, ended=ending, start_s=r.start_s,
            end_s=float(host.t_s), ticks=k, force_end_N=tuple(float(f) for f in F_s),
            peak_force_N=t.peak_force_N, pose_error_m=err, contact_time_s=t.contact_time_s,
            travel_m=t.travel_m, stretched=r.motion.stretched, ramp_from_N=r.force.ramp_from,
            off_setpoint=self.termination.off_setpoint(instr, k, r.force, t, ending),
            pose_error_rad=err_rad, settling=t.settling,
        )
        self.outcomes.append(out)
        self._running = None
        if self.on_instruction is not None:
            self.on_instruction(r.instr, out)

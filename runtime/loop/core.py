"""The one loop: read → slow level → driver → servo → write → trace, on a deterministic
clock, over a plant boundary (``runtime.loop.boundary``).

Each servo tick (period T, the boundary's):

1. read the sensed wrench and q, q̇ (``PlantBoundary.read``); an injected sensor fault
   (``runtime.faults``) corrupts the reading here, and the reading watchdog checks it
   (a reading no contact could produce is replaced by the last good one; a frozen one
   faults);
2. every ``dyn_every``-th tick: the slow level (``Servo.update_dynamics``) and the slow
   monitors (joint limits, singularity) — or, ``SimConfig.slow_level = "spread"``, the
   monitors only: the slow level at that tick's q runs a stage a tick over its period
   after each tick's write (step 6), installed on its last tick for the next
   (``Servo.begin_dynamics``: no tick carries all of it, none of it delays a torque; a
   driver's choice); at the end of each torque window the torque watchdog (a joint that
   does not follow its torque);
3. the driver (the decoder) writes the set-point and, at boundaries, the task;
4. the fast level computes Γ; it enters a queue ``latency_periods`` deep;
5. the torque from ``latency_periods`` ticks ago is written (``PlantBoundary.write``,
   clipped); an injected actuator fault changes what the motors deliver here;
6. the tick is traced; the fast monitors run (non-finite or diverging state, sensed
   force over the limit, sensed torque over ``limit torque``, torque saturation or
   sensor saturation lasting longer than their windows) and the contact's onset is
   noted (a fault soon after names its statement: ``Fault.cause``);
7. the period ends (``PlantBoundary.advance``: the simulator steps its physics with that
   torque held, a zero-order hold).

Time is an integer tick counter (t = k T): no wall clock anywhere, so a run is
reproducible bit for bit. A fault — a monitor's, a watchdog's, or one the driver raises
— and Ctrl-C end the run in a safe stop (``runtime.loop.safe_stop``) and a RunResult
that carries the fault. The loop is persistent: ``run`` may be called again, time
continues. Each run is framed by the boundary's ``begin`` and ``end`` (a driver starts
and ends the robot's torque control there).

What the loop knows of the contact is one contact model, ``contact``
(``ContactSprings``): ``SimConfig.contact`` if given (declared or identified), else the
boundary's own. The gain design, the decoder (``DecoderHost.contact``,
``contact_model``), the force laws and the reading watchdog read it there.

The monitors, watchdogs, gain design and safe stop are objects of their own
(``monitors``, ``watchdogs``, ``gain_design``, ``safe_stop``); the tick calls them through
bound methods fetched once.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal, Protocol

import numpy as np

from runtime.compensator import ContactModel
from runtime.errors import Fault
from runtime.faults import Injector
from runtime.gains import ResolvedGains
from runtime.instructions import Gains, Phase, Source, Spec
from runtime.loop.config import RunResult, SimConfig, SimConfigError
from runtime.loop.gain_design import GainDesign
from runtime.loop.located import located_fault
from runtime.loop.monitors import FastMonitors, SlowMonitors
from runtime.loop.safe_stop import SafeStop, SafeStopper
from runtime.loop.watchdogs import ContactOnset, ReadingWatchdog, TorqueWatchdog
from runtime.rates import dynamics_rate_problem
from runtime.rules import contact_threshold_N
from runtime.servo import Servo, Setpoint
from runtime.trace import PHASE_CODE, Trace

if TYPE_CHECKING:
    from runtime.loop.boundary import ContactSprings, PlantBoundary


class Driver(Protocol):
    """What the loop calls: the decoder, or a scripted driver in tests.

    A driver may also have ``current_limits`` (``runtime.instructions.Limits`` or None):
    the fast monitors then check its ``force_N`` and ``torque_Nm`` every tick; and
    ``instructions`` (``runtime.instructions.Instruction``, …): a loop that prepares its
    gains (``SimConfig.slow_level = "spread"``) designs each one's (gains, spec) before
    the run's first tick; and ``follows_task_frames`` (True: the trace gains the frame
    columns, ``runtime.trace.FRAME_COLUMNS``)."""

    current_source: Source | None

    def begin(self, sim: ServoLoop) -> None: ...

    def tick(self, sim: ServoLoop) -> bool:
        """Fill ``sim.setpoint``, call ``sim.servo.set_task`` at boundaries; False when done."""
        ...


class HoldDriver:
    """Holds the pose the arm is at when it begins, for ``duration_s``."""

    current_source: Source | None = None

    def __init__(self, duration_s: float) -> None:
        self.duration_s = duration_s
        self._end_tick = 0

    def begin(self, sim: ServoLoop) -> None:
        sim.hold_here()
        self._end_tick = sim.tick_count + round(self.duration_s / sim.servo_period_s)

    def tick(self, sim: ServoLoop) -> bool:
        return sim.tick_count < self._end_tick


class ServoLoop:
    """One live arm behind a plant boundary: model, servo, trace, set-point and clock,
    the monitors, watchdogs and safe stop. ``runtime.simulation.Simulation`` is the loop
    over the simulated plant."""

    def __init__(self, config: SimConfig, boundary: PlantBoundary) -> None:
        from runtime.model import RobotModel

        self.config = cfg = config
        assert cfg.dynamics_rate_hz is not None  # resolved by SimConfig
        if cfg.latency_periods < 0:
            raise SimConfigError("latency_periods must be >= 0")
        self.boundary = boundary
        """What the loop reads and writes each tick (``runtime.loop.boundary``)."""
        self.servo_period_s = T = float(boundary.servo_period_s)
        servo_hz = 1.0 / T
        problem = dynamics_rate_problem(cfg.dynamics_rate_hz, servo_hz)
        if problem is not None:
            raise SimConfigError(problem)
        self.dyn_every = round(servo_hz / cfg.dynamics_rate_hz)
        self.robot = boundary.robot
        """The arm (``runtime.robots.RobotDescription``): the model is built from it."""
        self.contact: ContactSprings = (cfg.contact if cfg.contact is not None
                                        else boundary.contact)
        """The contact model the gains, the force laws and the watchdogs design for."""
        self.model = RobotModel(self.robot, tool=boundary.sensor.tool,
                                tool_sag_m=boundary.sensor.sag_m)
        self.servo = Servo(self.model, boundary.torque_limits_Nm, cfg.servo, servo_period_s=T)
        if not cfg.plant.friction:  # an arm simulated without friction: none fed forward
            self.servo.set_joint_friction(np.zeros(self.model.nv))
        self.trace = Trace(n_joints=self.model.nv, robot=self.robot.name)
        self.setpoint = Setpoint()
        self.F_s = np.zeros(6)
        """The sensed force of the latest tick (base frame, N and N·m)."""
        self.tick_count = 0
        self.lost_joints: set[int] = set()
        """Joints (1-based) the torque watchdog found not following their torque."""
        self.safe_stop_report: SafeStop | None = None
        """What the latest safe stop achieved (None: none yet)."""
        self.warnings: list[str] = []
        """What the watchdogs handled without stopping in the latest run."""
        self.watch_peak = {"reading": 0.0, "torque": 0.0}
        """The largest ratio of each watchdog's measure to its bound so far (1 trips it;
        for the torque, the least over the windows in a row the rule needs): the margin
        left, for benches and tests."""
        self._latency = int(cfg.latency_periods)
        self._queue = np.zeros((cfg.latency_periods + 1, self.model.nv))
        self._sat_queue = np.zeros(cfg.latency_periods + 1, dtype=bool)
        self._primed = False
        self._traced_phase: Phase | None = None
        self._phase_code = 0
        self._trace_on = bool(cfg.trace)
        self._in_safe_stop = False
        self._driver_source: Source | None = None
        self._declined_tick: int | None = None
        """The tick a driver declined (its ``tick`` returned False: the run ended on it,
        read, not run); a run that ``continues`` resumes it (None: none to resume)."""
        self._interrupt: Any = None
        # the injector, between the boundary and the servo
        inj = Injector(cfg.inject, T, self.n_joints) if cfg.inject else None
        self._injector = inj
        self._inj_sensor = inj is not None and inj.has_sensor
        self._inj_torque = inj is not None and inj.has_torque
        self._inj_stall = inj is not None and inj.has_stall
        # the parts of their own, and the bound methods the tick calls
        sensor = boundary.sensor
        # Contact onset: above the decoder's floor (the wrist payload's m·a is no contact).
        touch_N = contact_threshold_N(cfg.contact_N, float(sensor.mass_past_kg))
        self.onset = ContactOnset(touch_N, round(cfg.impact_cause_window_s / T))
        self.slow_monitors = SlowMonitors(cfg, self.robot, self.servo, T)
        self.fast_monitors = FastMonitors(cfg, self.F_s, sensor, self.onset, T)
        self.reading_watchdog = ReadingWatchdog(cfg.watch, boundary, self.servo, touch_N,
                                                self.watch_peak, self.warnings, self.contact,
                                                static_friction=cfg.plant.friction_noslip)
        self.torque_watchdog = TorqueWatchdog(cfg.watch, boundary, self.servo, self.model,
                                              self.F_s, self.watch_peak, self.lost_joints)
        # The design's delay: the loop's own queue and the boundary's transport (a real
        # robot applies a command in the cycle after the state it answers).
        self.design_latency_periods = int(cfg.latency_periods) + int(boundary.latency_periods)
        self.gain_design = GainDesign(self.servo, self.contact, T, self.design_latency_periods,
                                      self.friction_at_tool_N)
        self._safe_stopper = SafeStopper(cfg, T)
        self._read = boundary.read
        self._write = boundary.write
        self._advance = boundary.advance
        self._check_slow = self.slow_monitors.check
        self._check_fast = self.fast_monitors.check
        self._check_reading = self.reading_watchdog.check
        self._window_reading = self.torque_watchdog.add_reading
        self._window_torque = self.torque_watchdog.add_torque
        self._check_torque = self.torque_watchdog.check
        self._watch_on = bool(cfg.watchdogs)
        self._watching = self._watch_on
        self._spread = cfg.slow_level == "spread"
        S, D = self.servo.dynamics_stages, self.dyn_every
        self._stages_at = [(p + 1) * S // D - p * S // D for p in range(D)]
        """Spread slow level: how many of its stages run on each tick of its period."""
        self.reset()

    @property
    def n_joints(self) -> int:
        return int(np.asarray(self.boundary.q).shape[0])

    @property
    def force_limit_N(self) -> float | None:
        """An explicit force limit (N) checked every tick besides the driver's, or None."""
        return self.fast_monitors.force_limit_N

    @force_limit_N.setter
    def force_limit_N(self, value: float | None) -> None:
        self.fast_monitors.force_limit_N = value

    @property
    def current_source(self) -> Source | None:
        """The statement the driver was on at the start of the latest tick (None before a
        run's first tick, or for a driver without sources)."""
        return self._driver_source

    # --- set-up -----------------------------------------------------------------

    def reset(self, q: np.ndarray | None = None) -> None:
        """Back to the home pose (or q) at rest, t = 0, holding position; trace cleared."""
        self.boundary.reset(q)
        self.tick_count = 0
        self.lost_joints.clear()  # the injected losses count from t = 0 again
        self.trace.clear()
        self._primed = False
        if self._injector is not None:
            self._injector.reset()
        self._restart_watch()
        self.servo.update_dynamics(np.asarray(self.boundary.q))
        self.hold_here()

    @property
    def t_s(self) -> float:
        """The loop's time of the current tick, s."""
        return self.tick_count * self.servo_period_s

    def effective_mass(self, u: np.ndarray | None = None) -> tuple[float, float]:
        """(m_eff = 1/(uᵀΛ⁻¹u), m_z = uᵀΛu) in kg along unit 6-vector u (default base z)."""
        if u is None:
            u = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
        return self.servo.m_eff(u)

    @property
    def friction_at_tool_N(self) -> float:
        """The Coulomb friction seen at the tool (N): the contact model's, else the
        description's."""
        f = self.contact.friction_N
        return float(self.robot.friction_at_tool_N if f is None else f)

    def contact_model(self, u: np.ndarray) -> ContactModel:
        """The contact along the unit 6-vector u that a force law designs from (the
        compensator's), from the contact model (``contact``): its springs, resonance,
        friction and damping; the mass the contact moves its own along base z if it has
        one (identified), else the arm's effective mass 1/(uᵀΛ⁻¹u) at this pose."""
        m_eff, _ = self.servo.m_eff(u)
        c = self.contact
        if c.m_eff_kg is not None and abs(float(u[2])) > 1.0 - 1e-6:
            m_eff = c.m_eff_kg
        return ContactModel(c.k_effective_N_m, m_eff, c.resonance_hz,
                            self.friction_at_tool_N, c.damping_N_s_m)

    def resolve_gains(self, gains: Gains | None = None, spec: Spec | None = None, *,
                      settling: bool = False) -> ResolvedGains:
        """The default gains for this arm's rates, contact, current effective mass and
        latency, ``gains``' non-None fields taking precedence (``GainDesign.resolve``;
        ``settling``: a settling move's)."""
        return self.gain_design.resolve(gains, spec, settling=settling)

    def hold_here(self) -> None:
        """Position control everywhere at the current pose, at rest, default gains."""
        self._declined_tick = None  # a new task: no driver's run to continue
        self.servo.update_dynamics(np.asarray(self.boundary.q))
        self.setpoint.hold(self.servo.x_slow, self.servo.R_slow)
        self.servo.set_settling(False)
        self.servo.set_task(
            Spec.position_everywhere(), Phase.FREE, np.zeros(6), self.resolve_gains()
        )

    # --- the loop -----------------------------------------------------------------

    def _tick(self, driver: Driver | None, *, resume: bool = False) -> bool:
        """One servo tick (see the module docstring). Raises Fault from a monitor.
        ``resume``: the tick a driver declined, already read (steps 1–2), from step 3."""
        # Hot path: the parts' bound methods and the boundary's buffers, fetched once.
        boundary, servo = self.boundary, self.servo
        F_s = self.F_s
        q, qd = boundary.q, boundary.qd
        k = self.tick_count
        watching = self._watching
        if not resume:
            F_s[:] = self._read()
            if self._inj_sensor:  # between the boundary's reading and the servo
                self._injector.sensor(k, F_s)  # type: ignore[union-attr]
            if self._inj_stall:  # a late tick (a driver misses the robot's deadline)
                self._injector.stall(k)  # type: ignore[union-attr]
            window_full = False
            if watching:
                self._check_reading(F_s, driver, k)
                window_full = self._window_reading(F_s)
            if self._spread:  # the stages run after the write (below)
                if k % self.dyn_every == 0 and not self._in_safe_stop:
                    self._check_slow(q, k, self._driver_source)
            elif k % self.dyn_every == 0:
                servo.update_dynamics(q)
                if not self._in_safe_stop:
                    self._check_slow(q, k, self._driver_source)
            if window_full:
                self._check_torque(qd, driver, k)
        if driver is not None:
            stop = self._interrupt
            if stop is not None and stop.is_set():  # where a driver's own check would be
                stop.clear()
                raise located_fault("interrupted", "interrupted by the user", driver, self.t_s)
            if not driver.tick(self):
                self._declined_tick = k
                return False  # the driver is done: this tick is not run
        tau = servo.tick(q, qd, F_s, self.setpoint)
        L = self._latency
        # The servo clips to the limits and flags it; the flag travels with its torque.
        if L == 0:
            applied = tau
            sat = servo.saturated
        else:
            queue = self._queue
            if not self._primed:
                queue[:] = tau
                self._sat_queue[:] = servo.saturated
                self._primed = True
            queue[k % (L + 1)] = tau
            self._sat_queue[k % (L + 1)] = servo.saturated
            applied = queue[(k + 1) % (L + 1)]  # written L ticks ago
            sat = bool(self._sat_queue[(k + 1) % (L + 1)])
        if watching:
            self._window_torque(applied, sat)
        if self._inj_torque:  # between the servo's torque and the boundary
            applied = self._injector.torque(k, applied)  # type: ignore[union-attr]
        sat = self._write(applied) or sat
        if self._trace_on:
            src = None if driver is None else driver.current_source
            phase = servo.phase
            if phase is not self._traced_phase:  # (an Enum's hash is a Python call)
                self._traced_phase, self._phase_code = phase, PHASE_CODE[phase]
            self.trace.record(
                k * self.servo_period_s,  # = self.t_s
                servo.x,
                servo.rpy(),
                servo.xdot,
                F_s,
                servo.F_d,
                self._phase_code,
                0 if src is None else src.line,
                sat,
                q,
            )
            self.trace.record_frames(servo.spec.task_rotation)
        if not self._in_safe_stop:
            self._check_fast(driver, qd, sat, k, self._driver_source)
        if self._spread:  # after the write: not between the reading and the torque
            p = k % self.dyn_every
            if p == 0:
                servo.begin_dynamics(q)
            for _ in range(self._stages_at[p]):
                servo.step_dynamics()
        self._advance()
        self.tick_count = k + 1
        return True

    def _restart_watch(self) -> None:
        """Start the watchdogs and the contact-onset record afresh from the present
        reading and state."""
        self.reading_watchdog.restart(self.F_s)
        self.torque_watchdog.restart(self.F_s, self.boundary.qd)
        self.onset.restart()

    def run(
        self,
        driver: Driver,
        *,
        max_time_s: float | None = None,
        on_tick: Any = None,
        interrupt: Any = None,
        continues: bool = False,
    ) -> RunResult:
        """Run ``driver`` until it is done, ``max_time_s`` of the loop's time passed, or a
        fault (then a safe stop). ``on_tick(sim)`` is called after every tick (viewer,
        video). ``interrupt``: a ``threading.Event`` (set from any thread) that stops the
        run at the next tick with an ``interrupted`` fault (it is cleared). A Fault never
        escapes: it is in the result.

        ``continues``: ``driver`` goes on where the previous run's driver finished, as if
        one driver ran both (the REPL: one run per statement, one simulation): the tick
        that driver declined is resumed, not read again (a second reading would draw the
        sensor noise again), and the monitors' windows, the watchdogs and the contact's
        onset go on as they were. Only after a run that ended "done" with nothing run
        since; otherwise the run starts afresh as without it."""
        start_tick = self.tick_count
        resume = continues and self._declined_tick == start_tick
        # (checked in the loop itself: a wrapper driver doing it cost 3 µs a tick)
        self._interrupt = interrupt
        trace_start = len(self.trace)
        if self.boundary.begin():  # a driver's arm moved on since its latest reading
            self.servo.update_dynamics(np.asarray(self.boundary.q))
            resume = False
        self.fast_monitors.begin(driver, continues=resume)
        if getattr(driver, "follows_task_frames", False):
            self.trace.enable_frames()
        self.warnings.clear()
        if self._spread:  # no instruction boundary designs gains inside a tick
            self.gain_design.prepare((i.gains, i.spec)
                                     for i in getattr(driver, "instructions", ()))
        if not resume:
            self._driver_source = None
            self._restart_watch()
        end_tick = (
            None if max_time_s is None else start_tick + round(max_time_s / self.servo_period_s)
        )
        try:
            return self._run(driver, start_tick, trace_start, end_tick, on_tick, resume)
        finally:
            self.boundary.end()

    def _run(self, driver: Driver, start_tick: int, trace_start: int, end_tick: int | None,
             on_tick: Any, resume: bool = False) -> RunResult:
        status: Literal["done", "time_limit", "fault", "interrupted"] = "done"
        try:
            driver.begin(self)
            while True:
                if end_tick is not None and self.tick_count >= end_tick:
                    status = "time_limit"
                    break
                if not resume:  # (resumed: the statement that ran over the last period)
                    self._driver_source = driver.current_source
                if not self._tick(driver, resume=resume):
                    break
                resume = False
                if on_tick is not None:
                    on_tick(self)
        except Fault as f:
            if f.t_s is None:
                f.t_s = self.t_s
            if f.cause is None:
                f.cause = self.impact_cause()
            self.safe_stop(f)
            return RunResult("fault", self.t_s, self.tick_count - start_tick, f, trace_start,
                             tuple(self.warnings))
        except KeyboardInterrupt:
            stop = Fault("interrupted", "interrupted by the user", driver.current_source, self.t_s)
            self.safe_stop(stop)
            n = self.tick_count - start_tick
            return RunResult("interrupted", self.t_s, n, stop, trace_start, tuple(self.warnings))
        return RunResult(status, self.t_s, self.tick_count - start_tick, None, trace_start,
                         tuple(self.warnings))

    def impact_cause(self) -> Source | None:
        """The statement that made the current contact, if it began within
        ``SimConfig.impact_cause_window_s`` (a fault now is the impact's doing)."""
        return self.onset.cause(self.tick_count)

    def hold(self, duration_s: float) -> RunResult:
        """Hold the current pose for ``duration_s`` of the loop's time."""
        return self.run(HoldDriver(duration_s))

    # --- the safe stop (runtime.loop.safe_stop) -----------------------------------

    def safe_stop(self, fault: Fault | None = None) -> None:
        """Position control everywhere at the current pose, at rest; if in contact,
        backed off ``back_off_m`` against the sensed force; settle; keep the trace.
        A non-finite state cannot be held: the arm is then reset to rest where it was
        last finite (or home). What it achieved: ``safe_stop_report``."""
        self._in_safe_stop = True
        self._declined_tick = None
        self._watching = False
        try:
            self.safe_stop_report = self._safe_stopper.run(self, fault)
        except Fault as lost:  # a driver's robot that can no longer be driven
            self.safe_stop_report = SafeStop(
                uncontrolled_joints=tuple(range(1, self.n_joints + 1)),
                sensor_trusted=False, unreachable=lost.message)
        finally:
            self._in_safe_stop = False
            self._watching = self._watch_on
            self._restart_watch()

    def restart_torque_queue(self) -> None:
        """The latency queue fills from the next command (the safe stop's new task)."""
        self._primed = False

    def settle(self, ticks: int) -> None:
        """Run ``ticks`` ticks under the current task with no driver (the safe stop's)."""
        for _ in range(ticks):
            self._tick(None)

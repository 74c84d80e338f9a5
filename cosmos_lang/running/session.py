"""The session: one live arm — simulated, or a real one over a driver — driven by the
language.

A ``Session`` holds a cosmos_lang ``Compiler`` (persistent bindings, procedures,
modes), a runtime ``Simulation`` (persistent arm: the pose, the clock and the
trace carry over from one ``execute`` to the next) and the record of what ran.
Both ``cosmos run`` (one ``execute`` of a whole program) and the REPL (one
``execute`` per statement typed) drive it.

    session = Session(SessionOptions(friction=True))
    result = session.execute("contact z at -4in/s\\nforce z -20oz for 0.5s",
                             on_statement=print)
    result.ok, result.fault, result.statements, result.real_time_factor
    session.trace          # the whole session's per-tick trace (runtime.trace.Trace)
    session.reset()        # the arm back home, the clock at 0, the trace cleared

Errors: ``execute`` raises the language's ``CompileError`` (a ``CosmosError``)
when the text does not compile — nothing has moved then. A run-time ``Fault``
is *not* raised: the Simulation has already stopped the arm safely, the result
carries the fault, and the session stays usable (the next ``execute`` starts
from where the arm stopped). ``interrupt()`` (thread-safe, or SIGINT during
``execute``) ends the run at the next servo tick as a fault of kind
``interrupted``, with the same safe stop.

The Simulation is built on first use from the script's setup (``sensor``,
``rates``) with the command-line options taking precedence; a later setup
change (the REPL typing ``sensor wrist``) rebuilds it, from home.

With ``SessionOptions.connect`` (``franka://HOST``) the arm is a real one: the loop runs
over its driver (``runtime.hardware.Hardware``) instead of the simulator, with the same
decoder, servo, monitors and trace; a setup change reconnects (the arm stays where it
is). ``close()`` ends the connection.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import FrameType
from typing import TYPE_CHECKING, Any

from runtime import robots
from runtime.errors import CosmosError, Fault
from runtime.instructions import Instruction, Kind, Phase, Program, Sensor, Setup, Source

if TYPE_CHECKING:  # the heavy imports (pinocchio, mujoco) stay lazy: fast start-up
    from cosmos_lang.language.compiler import Compiler
    from runtime.decoder import Decoder, Outcome
    from runtime.simulation import Simulation
    from runtime.trace import Trace


@dataclass(frozen=True)
class SessionOptions:
    """What the user chose outside the script. ``None`` = the script's value, or
    else the run-time default. These override the script's setup. Each plant knob
    (``runtime.knobs.KNOBS``) is a field here of its config field's name."""

    servo_rate_hz: float | None = None
    dynamics_rate_hz: float | None = None
    sensor: Sensor | None = None
    robot: str | None = None
    """A built-in arm's name or a TOML descriptor's path (``--robot``;
    ``runtime.robots.get``); None = the script's ``robot``, else the default arm."""
    scene: str | None = None
    """A built-in scene's name or a TOML scene file's path (``--scene``); None = the
    script's ``scene``, else the table. It replaces the script's statement, its
    parameters included."""
    scene_params: tuple[tuple[str, str], ...] = ()
    """The scene's parameters (``--scene-param``): (name, value as the language writes
    it, ``2mm``), over the scene's in effect; the compiler checks them."""
    tool: str | None = None
    """The tool's end (``--tool``); None = the script's ``tool``, else round."""
    friction_noslip: bool | None = None
    """Static friction at the contact (``--noslip``); None = auto
    (``runtime.knobs.friction_noslip``: on for every scene but the table)."""
    friction: bool = True
    seed: int = 0
    latency_periods: int = 0
    """Whole servo periods of computation delay between measuring and acting."""
    realtime: bool = False
    """Pace the simulation to the wall clock (for watching it)."""
    k_sensor_N_m: float | None = None
    k_env_N_m: float | None = None
    noise_N: float | None = None
    max_time_s: float | None = None
    """Cap on the simulated time of one ``execute`` (a fault ``timeout`` past it)."""
    stiffness_factor: float = 1.0
    """Plant mismatch: the true sensor stiffness / the rated one (``PlantConfig``)."""
    payload_error_kg: float = 0.0
    """Plant mismatch: mass past the sensor the model does not know."""
    friction_factor: float = 1.0
    """Plant mismatch: the joint friction / the arm's."""
    deadband_fraction: float = 0.0
    """The actuators' torque dead band, a fraction of each joint's maximum torque."""
    torque_loop_gain: float = 0.0
    """Joint torque sensing: the gain of each joint's torque loop (0 = none)."""
    inject: tuple[Any, ...] = ()
    """Injected sensor and actuator faults (``runtime.faults.Injection``; ``--inject``)."""
    connect: str | None = None
    """A real arm's address (``franka://HOST``; ``runtime.drivers.connect``): the loop
    drives it instead of the simulator. None: the simulation."""
    ft: str | None = None
    """With ``connect``: its force sensor (``netft://HOST[:PORT]``); None: the robot's own
    wrench estimate."""
    driver_limits: Any = None
    """With ``connect``: what the driver enforces every tick
    (``runtime.drivers.franka.DriverLimits``); None: its defaults (libfranka's torque
    rate, the sensor's range × 2 as the force ceiling)."""
    contact: Any = None
    """The contact model the controller designs from (``runtime.loop.boundary
    .ContactSprings``: declared or identified, ``cosmos run --contact``); None: the
    simulated plant's own, or over a driver the declared one (sensor and ``--k-env``)."""


@dataclass(frozen=True)
class StatementResult:
    """How one instruction (one statement, or one step of a compound one) ended."""

    index: int
    """Position in the executed instruction sequence (0-based)."""
    source: Source
    kind: Kind
    phase: Phase
    ended: str
    """The decoder's ending (``reached``, ``duration``, ``contact``, ``settled``,
    ``until``, ``timeout``), or ``fault`` / ``interrupted``."""
    start_s: float
    end_s: float
    force_end_N: tuple[float, ...] = (0.0,) * 6
    """Sensed force/torque at the end, base frame."""
    peak_force_N: float = 0.0
    pose_error_m: float = 0.0
    travel_m: float | None = None
    contact_time_s: float | None = None
    outcome: Outcome | None = None
    """The decoder's own record (None for the instruction a fault interrupted)."""

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


@dataclass(frozen=True)
class ExecResult:
    """The outcome of one ``Session.execute``.

    Rows ``trace_start:trace_end`` of ``Session.trace`` are this run's ticks.
    """

    instructions: tuple[Instruction, ...]
    statements: tuple[StatementResult, ...]
    fault: Fault | None
    start_s: float
    end_s: float
    wall_s: float
    trace_start: int
    trace_end: int
    program: Program | None = None
    notes: tuple[str, ...] = ()
    """Things the user should know (e.g. the simulation was rebuilt for a new setup)."""

    @property
    def ok(self) -> bool:
        return self.fault is None

    @property
    def sim_s(self) -> float:
        return self.end_s - self.start_s

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.inf


OnStatement = Callable[[StatementResult], None]
OnTick = Callable[[Any], None]
"""Called after every servo tick with the Simulation (keep it cheap)."""


@dataclass(frozen=True)
class EffectiveSetup:
    """The configuration the Simulation was built with (script setup + options)."""

    sensor: Sensor
    servo_rate_hz: float | None
    dynamics_rate_hz: float | None
    robot: str = robots.DEFAULT_ROBOT
    """The arm's name or descriptor path, as ``runtime.robots.get`` takes it."""
    scene: str = "table"
    scene_params: tuple[tuple[str, float], ...] = ()
    """(name, SI value): the compiler's, checked, options over the script."""
    tool: str = "round"


class Session:
    """One live arm driven by the language. See the module docstring."""

    def __init__(self, options: SessionOptions | None = None, *, file: str = "<script>") -> None:
        self.options = options or SessionOptions()
        self.file = file
        if self.options.robot is not None:
            robots.get(self.options.robot)  # a bad --robot is a RobotError now, not mid-run
        self.compiler = self.new_compiler()
        self.force_unit: tuple[str, float] = ("N", 1.0)
        self.length_unit: tuple[str, float] = ("m", 1.0)
        self.history: list[ExecResult] = []
        self._sim: Any = None  # a Simulation, or runtime.hardware.Hardware (connect)
        self._setup: EffectiveSetup | None = None
        self._decoder: Decoder | None = None
        """The decoder of the last ``execute``, while the next may continue it: that run
        finished every instruction on this Simulation and nothing has run since."""
        self._robot_address: Any = None
        if self.options.connect is not None:  # a bad address: a ConnectError now
            from runtime.drivers.connect import robot_address, sensor_address

            self._robot_address = robot_address(self.options.connect)
            if self.options.ft is not None:
                sensor_address(self.options.ft)
        self._interrupt = threading.Event()

    def new_compiler(self) -> Compiler:
        """A fresh Compiler for this session's options: the sensor, arm and table
        stiffness (``--k-env``) the run will have override the script's for the checks
        and the advice, so the run gets the warnings ``cosmos check`` gives."""
        from cosmos_lang.language.compiler import Compiler

        o = self.options
        return Compiler(file=self.file, sensor=o.sensor, robot=o.robot, k_env_N_m=o.k_env_N_m,
                        **self.scene_keywords())

    def scene_keywords(self) -> dict[str, Any]:
        """The options' scene, its parameters, tool and static friction, as ``Compiler``
        (and ``compile_with``) takes them."""
        o = self.options
        return {"scene": o.scene, "scene_params": tuple(o.scene_params), "tool": o.tool,
                "noslip": o.friction_noslip}

    # --- the simulation ------------------------------------------------------------

    def effective_setup(self, setup: Setup | None = None) -> EffectiveSetup:
        """The script's ``setup`` (default: the compiler's) with the options on top."""
        s = setup if setup is not None else _compiler_setup(self.compiler)
        o = self.options
        if self._robot_address is not None:  # the driver's arm at the robot's rate
            from runtime.drivers.connect import SERVO_RATE_HZ

            return EffectiveSetup(
                sensor=o.sensor if o.sensor is not None else s.sensor,
                servo_rate_hz=SERVO_RATE_HZ,
                dynamics_rate_hz=(o.dynamics_rate_hz if o.dynamics_rate_hz is not None
                                  else s.dynamics_rate_hz),
                robot=self._robot_address.robot)
        return EffectiveSetup(
            sensor=o.sensor if o.sensor is not None else s.sensor,
            servo_rate_hz=o.servo_rate_hz if o.servo_rate_hz is not None else s.servo_rate_hz,
            dynamics_rate_hz=(
                o.dynamics_rate_hz if o.dynamics_rate_hz is not None else s.dynamics_rate_hz
            ),
            robot=o.robot if o.robot is not None else s.robot,
            # the compiler's setup holds the run's scene and tool (its options over the
            # script's, checked); a program compiled without them keeps its own
            scene=s.scene, scene_params=tuple(s.scene_params), tool=s.tool,
        )

    @property
    def robot(self) -> robots.RobotDescription:
        """The arm the session drives (the option, else the script's, else the default)."""
        es = self._setup or self.effective_setup()
        return robots.get(es.robot)

    def sim_config(self, setup: EffectiveSetup | None = None) -> Any:
        """The ``runtime.simulation.SimConfig`` for a setup (default: the current one)."""
        from runtime.knobs import KNOBS, config_kwargs, friction_noslip
        from runtime.plant import PlantConfig
        from runtime.simulation import SimConfig

        es = setup or self._setup or self.effective_setup()
        o = self.options
        # the knobs the script's setup may set too: the options over the script (``es``)
        plant_kw, sim_kw = config_kwargs(
            {k.field: getattr(es if k.setup else o, k.field) for k in KNOBS.values()})
        if friction_noslip(o.friction_noslip, es.scene):  # off: PlantConfig's own
            plant_kw["friction_noslip"] = True
        sim_kw["plant"] = PlantConfig(**plant_kw)
        if o.inject:
            sim_kw["inject"] = tuple(o.inject)
        if o.contact is not None:
            sim_kw["contact"] = self._contact_model(es)
        return SimConfig(**sim_kw)

    def _contact_model(self, es: EffectiveSetup) -> Any:
        """``SessionOptions.contact`` as the loop's ``ContactSprings``: a fit (``cosmos
        identify --json``'s dict) becomes one for the run's sensor."""
        from runtime.loop.boundary import ContactSprings
        from runtime.sensors import sensor_spec

        c = self.options.contact
        if isinstance(c, ContactSprings):
            return c
        k_s = sensor_spec(es.sensor, self.options.k_sensor_N_m).k_sensor_N_m
        return ContactSprings.identified(dict(c), float(k_s), str(c.get("where", "")))

    @property
    def connected(self) -> bool:
        """Whether the arm is a real one (``SessionOptions.connect``)."""
        return self._robot_address is not None

    @property
    def simulation(self) -> Simulation:
        """The live loop (built on first use): the Simulation, or with ``connect`` the
        ``runtime.hardware.Hardware`` over the real arm (the same loop's interface)."""
        if self._sim is None:
            self._build(self.effective_setup())
        assert self._sim is not None
        return self._sim

    @property
    def has_simulation(self) -> bool:
        return self._sim is not None

    @property
    def trace(self) -> Trace:
        return self.simulation.trace

    @property
    def t_s(self) -> float:
        return float(self._sim.t_s) if self._sim is not None else 0.0

    def _build(self, setup: EffectiveSetup) -> None:
        if self._robot_address is not None:
            self._build_hardware(setup)
            return
        from runtime.simulation import Simulation

        self._sim = Simulation(self.sim_config(setup))
        self._setup = setup
        self._decoder = None

    def _build_hardware(self, setup: EffectiveSetup) -> None:
        from runtime.drivers.connect import sensor_address
        from runtime.hardware import Hardware
        from runtime.sensors import sensor_spec

        self.close()
        o = self.options
        cfg = self.sim_config(setup)
        self._sim = Hardware(
            cfg, self._robot_address,
            sensor=sensor_spec(setup.sensor, o.k_sensor_N_m),
            ft=None if o.ft is None else sensor_address(o.ft), contact=cfg.contact,
            limits=o.driver_limits)
        self._setup = setup

    def close(self) -> None:
        """End a real arm's connection (its control stopped, the arm held by the robot);
        nothing for a simulation. The session builds anew on its next use."""
        if self._robot_address is not None and self._sim is not None:
            sim, self._sim = self._sim, None
            sim.close()

    def reset(self) -> None:
        """The arm back home at rest, the clock at 0, the trace cleared. Bindings
        and procedures (the compiler's state) are kept."""
        if self._sim is not None:
            self._sim.reset()
        self._decoder = None
        self.history.clear()
        self._interrupt.clear()

    def interrupt(self) -> None:
        """Stop the running ``execute`` at the next servo tick (from any thread)."""
        self._interrupt.set()

    # --- running ---------------------------------------------------------------------

    def compile(self, text: str) -> tuple[Instruction, ...]:
        """Compile ``text`` in the session's context (raises ``CompileError``)."""
        return tuple(self.compiler.compile(text))

    def execute(
        self,
        what: str | Program | Sequence[Instruction],
        *,
        on_statement: OnStatement | None = None,
        on_tick: OnTick | None = None,
        handle_sigint: bool = True,
    ) -> ExecResult:
        """Compile (if text) and run on the live arm; see the module docstring.

        ``on_statement`` is called as each instruction ends (and once for the
        one a fault stopped); ``on_tick(sim)`` after every servo tick.
        ``handle_sigint``: Ctrl-C during the run interrupts it cleanly (main
        thread only) instead of raising ``KeyboardInterrupt``.
        """
        program: Program | None = None
        if isinstance(what, str):
            instructions = self.compile(what)
            setup = _compiler_setup(self.compiler)
        elif isinstance(what, Program):
            program = what
            instructions = tuple(what.instructions)
            setup = what.setup
            self.force_unit, self.length_unit = what.force_unit, what.length_unit
        else:
            instructions = tuple(what)
            setup = None
        if isinstance(what, str):
            self._units_from_compiler()

        notes: list[str] = []
        es = self.effective_setup(setup)
        if self._sim is None:
            self._build(es)
        elif self._setup is not None and es != self._setup:
            self._build(es)
            notes.append(f"setup changed ({_setup_words(es)}): " + (
                "reconnected to the arm where it stands" if self.connected
                else "the arm was reset to home"))
        sim = self.simulation

        from runtime.decoder import Decoder

        records: list[StatementResult] = []

        def finished(instr: Instruction, out: Outcome) -> None:
            rec = StatementResult(
                index=out.index, source=instr.source, kind=instr.kind, phase=instr.phase,
                ended=out.ended.value, start_s=out.start_s, end_s=out.end_s,
                force_end_N=tuple(out.force_end_N), peak_force_N=out.peak_force_N,
                pose_error_m=out.pose_error_m, travel_m=out.travel_m,
                contact_time_s=out.contact_time_s, outcome=out,
            )
            records.append(rec)
            if on_statement is not None:
                on_statement(rec)

        # One simulation, however the program comes: the decoder of the previous execute
        # (the REPL's previous statement) goes on with these instructions, as one run of
        # all of them would (the takeover after a contact, a ramp cut short, the contact
        # held); after a fault, a reset or a new arm, a fresh decoder starts from the servo.
        decoder, self._decoder = self._decoder, None
        continues = decoder is not None
        if decoder is not None:
            decoder.continue_with(instructions, on_instruction=finished)
        else:
            decoder = Decoder(instructions, on_instruction=finished)
        tick_cb = self._tick_callback(on_tick)
        trace_start = len(sim.trace)
        t0 = float(sim.t_s)
        fault: Fault | None = None
        self._interrupt.clear()
        previous_handler = self._install_sigint() if handle_sigint else None
        wall0 = time.perf_counter()
        try:
            # The decoder drives the loop directly; the loop checks the interrupt.
            run_kw: dict[str, Any] = {"on_tick": tick_cb, "interrupt": self._interrupt,
                                      "continues": continues}
            if self.options.max_time_s is not None:
                run_kw["max_time_s"] = self.options.max_time_s
            result = sim.run(decoder, **run_kw)
            fault = _fault_of(result)
            notes.extend(getattr(sim, "warnings_always", ()))
            if getattr(result, "status", "") == "done":
                self._decoder = decoder
            notes.extend(getattr(result, "warnings", ()))
            if getattr(result, "status", "") == "time_limit":
                notes.append(f"stopped after {self.options.max_time_s:g} s of simulated time "
                             "(the time limit): the rest of the program did not run")
        except Fault as f:  # a Simulation that re-raises after its safe stop
            fault = f
        except KeyboardInterrupt:  # Ctrl-C outside our handler (e.g. another thread)
            fault = Fault("interrupted", "interrupted by the user", decoder.current_source,
                          float(sim.t_s))
            sim.safe_stop(fault)
        finally:
            wall = time.perf_counter() - wall0
            if previous_handler is not None:
                signal.signal(signal.SIGINT, previous_handler)
        if fault is not None:
            last = records[-1].index if records else -1
            src = fault.source or decoder.current_source or Source(line=0)
            idx = last + 1
            instr = instructions[idx] if 0 <= idx < len(instructions) else None
            rec = StatementResult(
                index=idx, source=src,
                kind=instr.kind if instr is not None else Kind.WAIT,
                phase=instr.phase if instr is not None else Phase.FREE,
                ended="interrupted" if fault.kind == "interrupted" else "fault",
                start_s=records[-1].end_s if records else t0,
                end_s=fault.t_s if fault.t_s is not None else float(sim.t_s),
            )
            records.append(rec)
            if on_statement is not None:
                on_statement(rec)
        res = ExecResult(
            instructions=instructions, statements=tuple(records), fault=fault,
            start_s=t0, end_s=float(sim.t_s), wall_s=wall, trace_start=trace_start,
            trace_end=len(sim.trace), program=program, notes=tuple(notes),
        )
        self.history.append(res)
        return res

    def _units_from_compiler(self) -> None:
        """The units the REPL's statements so far wrote forces and lengths in."""
        from cosmos_lang.language.units import UNITS

        state = getattr(self.compiler, "state", None)
        for attr in ("force_unit", "length_unit"):
            name = getattr(state, attr, None)
            if isinstance(name, str) and name in UNITS:
                setattr(self, attr, (name, float(UNITS[name].to_si)))

    def _tick_callback(self, on_tick: OnTick | None) -> OnTick | None:
        if not self.options.realtime:
            return on_tick
        wall0 = time.perf_counter()
        t0 = float(self.simulation.t_s)

        def paced(sim: Any) -> None:
            if on_tick is not None:
                on_tick(sim)
            ahead = (float(sim.t_s) - t0) - (time.perf_counter() - wall0)
            if ahead > 2e-3:  # sleep in chunks: sub-ms sleeps are too coarse
                time.sleep(ahead)

        return paced

    def _install_sigint(self) -> Any:
        if threading.current_thread() is not threading.main_thread():
            return None

        def on_sigint(signum: int, frame: FrameType | None) -> None:
            self.interrupt()

        try:
            return signal.signal(signal.SIGINT, on_sigint)
        except ValueError:  # not in the main interpreter
            return None


def _compiler_setup(compiler: Any) -> Setup:
    s = getattr(compiler, "setup", None)
    return s if isinstance(s, Setup) else Setup()


def _setup_words(es: EffectiveSetup) -> str:
    parts = [f"robot {es.robot}", f"sensor {es.sensor.value}"]
    if es.scene != "table" or es.scene_params:
        parts.append(f"scene {es.scene}")
    if es.tool != "round":
        parts.append(f"tool {es.tool}")
    if es.servo_rate_hz is not None:
        parts.append(f"servo {es.servo_rate_hz:g} Hz")
    if es.dynamics_rate_hz is not None:
        parts.append(f"dynamics {es.dynamics_rate_hz:g} Hz")
    return ", ".join(parts)


def _fault_of(result: Any) -> Fault | None:
    f = getattr(result, "fault", None)
    return f if isinstance(f, Fault) else None


__all__ = [
    "CosmosError",
    "EffectiveSetup",
    "ExecResult",
    "OnStatement",
    "OnTick",
    "Session",
    "SessionOptions",
    "StatementResult",
]

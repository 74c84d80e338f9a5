"""The simulated arm: the servo loop (``runtime.loop``) over the MuJoCo plant.

``Simulation`` builds the plant of ``SimConfig.plant`` (``runtime.plant``), checks the
rates against its physics step (``runtime.rates``' rules, the checker's), and runs the
loop over it through the plant boundary (``runtime.plant.SimulatedPlant``). The loop
itself — the tick, the monitors, the watchdogs, the gain design, the safe stop, the
drivers of the Python API — is in ``runtime.loop``; its public names are importable
from here too.
"""

from __future__ import annotations

import numpy as np

from runtime.compensator import ContactModel, plant_contact_model
from runtime.loop.config import (
    DEFAULT_DYNAMICS_RATE_HZ,
    RunResult,
    SimConfig,
    SimConfigError,
    rates_problem,
)
from runtime.loop.core import Driver, HoldDriver, ServoLoop
from runtime.loop.monitors import SATURATION_FRACTION
from runtime.loop.safe_stop import SafeStop
from runtime.loop.scripted import ScriptedDriver, Segment
from runtime.loop.watchdogs import Watchdogs
from runtime.rates import DEFAULT_SERVO_RATE_HZ, PAPER_DYNAMICS_RATE_HZ, PAPER_SERVO_RATE_HZ

__all__ = [
    "DEFAULT_DYNAMICS_RATE_HZ",
    "DEFAULT_SERVO_RATE_HZ",
    "PAPER_DYNAMICS_RATE_HZ",
    "PAPER_SERVO_RATE_HZ",
    "SATURATION_FRACTION",
    "Driver",
    "HoldDriver",
    "RunResult",
    "SafeStop",
    "ScriptedDriver",
    "Segment",
    "SimConfig",
    "SimConfigError",
    "Simulation",
    "Watchdogs",
    "rates_problem",
]


class Simulation(ServoLoop):
    """One live simulated arm: the plant, and the loop over it (``ServoLoop``: model,
    servo, trace, set-point and clock)."""

    def __init__(self, config: SimConfig | None = None) -> None:
        from runtime.plant import Plant, SimulatedPlant

        cfg = config or SimConfig()
        assert cfg.dynamics_rate_hz is not None  # resolved by SimConfig
        problem = rates_problem(cfg)
        if problem is not None:
            raise SimConfigError(problem)
        self.plant = Plant(cfg.plant)
        """The simulated arm (MuJoCo): its ground truth, video and viewer."""
        boundary = SimulatedPlant(self.plant, cfg.servo_rate_hz)
        self.n_sub = boundary.n_sub
        """Physics steps per servo tick."""
        super().__init__(cfg, boundary)

    def contact_model(self, u: np.ndarray) -> ContactModel:
        """The simulated plant's own contact along u (``plant_contact_model``: its springs,
        the wrist payload's mode, the contact's damping, the friction if it is on);
        with ``SimConfig.contact`` (a declared or identified model), that one's
        (``ServoLoop.contact_model``)."""
        if self.config.contact is not None:
            return super().contact_model(u)
        return plant_contact_model(self, u)

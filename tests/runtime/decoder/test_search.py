"""``search spiral`` and ``until moved`` on the simulated arm (runtime/decoder: the spiral
motion, the ``moved`` conditions, the ``not_found`` fault): the hole scene's ground truth,
the table."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pytest

from runtime.decoder import Ending
from runtime.instructions import Sensor

if TYPE_CHECKING:
    from runtime.decoder import Decoder
    from runtime.loop.config import RunResult
    from runtime.simulation import Simulation


def _run(script: str, **plant: object) -> tuple[Simulation, Decoder, RunResult]:
    from cosmos_lang.language.compiler import Compiler
    from runtime.decoder import Decoder
    from runtime.plant import PlantConfig
    from runtime.simulation import SimConfig, Simulation

    c = Compiler("search.cos")
    c.compile(script)
    sim = Simulation(SimConfig(plant=PlantConfig(**plant)))  # type: ignore[arg-type]
    dec = Decoder(c.program().instructions)
    return sim, dec, sim.run(dec, max_time_s=20.0)


def test_until_moved_counts_from_where_the_statement_began() -> None:
    """Pressing on the table, a 10 mm move, then a 20 mm move that ends once it has moved
    5 mm: it stops 15 mm from where the first began, not 5."""
    sim, dec, res = _run("contact z with damping for 0.1s\nforce z -5N\n"
                         "move x 10mm at 10mm/s\n"
                         "move x 20mm at 10mm/s until moved x > 5mm\n")
    assert res.ok, res.fault
    first, last = dec.outcomes[-2], dec.outcomes[-1]
    assert first.ended is Ending.REACHED and last.ended is Ending.UNTIL
    a = sim.trace.array()
    ix, line = sim.trace.index, a[:, sim.trace.index["line"]]
    x3 = a[line == 3, ix["x"]]
    x4 = a[line == 4, ix["x"]]
    assert x4[-1] - x4[0] == pytest.approx(5e-3, abs=0.05e-3)  # one tick at 10 mm/s: 0.01 mm
    # from where the first move left it (within its reach tolerance of its 10 mm)
    assert x4[-1] - x3[0] == pytest.approx(x3[-1] - x3[0] + 5e-3, abs=0.05e-3)
    assert x4[-1] - x3[0] > 14e-3


def test_a_spiral_search_finds_the_hole_the_script_does_not_know() -> None:
    """The peg pressed with 5 N on the hole block 2.2 mm off the hole's axis: the spiral
    (4 mm, pitch 1 mm) passes over the hole and the peg drops into its chamfer: ``until
    moved z < -0.8mm`` ends it there, over the true hole."""
    dx, dy = 0.002, -0.001
    sim, dec, res = _run("sensor wrist\ncontact z with damping for 0.1s\nforce z -5N\n"
                         "search spiral 4mm pitch 1mm until moved z < -0.8mm\n",
                         sensor=Sensor.WRIST, scene="hole", tool="peg",
                         scene_params=(("dx", dx), ("dy", dy)), friction_noslip=True)
    assert res.ok, res.fault
    out = dec.outcomes[-1]
    assert out.ended is Ending.UNTIL
    tip, _ = sim.plant.tool_pose()
    (hole,) = sim.plant.scene.holes
    axis_xy = np.asarray(hole.top_centre_m)[:2] + sim.plant.scene_origin_m[:2]
    assert float(np.linalg.norm(tip[:2] - axis_xy)) < 0.7e-3  # over the hole
    # the spiral left the start: it was not found where the peg first pressed
    a = sim.trace.array()
    ix = sim.trace.index
    rows = a[a[:, ix["line"]] == 4]
    r = np.linalg.norm(rows[:, ix["x"]:ix["x"] + 2] - rows[0, ix["x"]:ix["x"] + 2], axis=1)
    assert r.max() > 1.0e-3


def test_a_spiral_with_nothing_to_find_is_a_located_fault() -> None:
    sim, _, res = _run("contact z with damping for 0.1s\nforce z -5N\n"
                       "search spiral 2mm pitch 1mm at 20mm/s until moved z < -1mm\n")
    assert res.status == "fault" and res.fault is not None
    f = res.fault
    assert f.kind == "not_found" and f.source is not None and f.source.line == 3
    assert "moved z < -1 mm" in str(f) and "radius 2 mm" in str(f)
    # it ran the whole spiral, out to 2 mm, on the table
    a = sim.trace.array()
    ix = sim.trace.index
    rows = a[a[:, ix["line"]] == 3]
    r = np.linalg.norm(rows[:, ix["x"]:ix["x"] + 2] - rows[0, ix["x"]:ix["x"] + 2], axis=1)
    assert 1.5e-3 < r.max() < 2.1e-3  # (sliding with friction at 20 mm/s, it lags inside)

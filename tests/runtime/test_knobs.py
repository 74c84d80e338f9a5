"""The plant knobs' table (runtime/knobs.py) against the configurations it feeds."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest

from runtime.errors import CosmosError
from runtime.knobs import KNOBS, KnobValueError, config_kwargs
from runtime.plant import PlantConfig
from runtime.simulation import SimConfig

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = {"plant": PlantConfig, "sim": SimConfig}


def test_every_knob_names_a_field_of_its_config() -> None:
    for k in KNOBS.values():
        names = {f.name for f in dataclasses.fields(CONFIGS[k.config])}
        assert k.field in names, f"{k.name}: {CONFIGS[k.config].__name__} has no {k.field}"
    flags = [k.flag for k in KNOBS.values() if k.flag is not None]
    assert len(flags) == len(set(flags))


@pytest.mark.parametrize("name", [k.name for k in KNOBS.values()
                                  if k.config == "plant" and k.kind == "float"
                                  and (k.positive or k.low is not None or k.below is not None)])
def test_the_plant_refuses_what_the_table_refuses(name: str) -> None:
    """A bound of the table is the plant's own: the value just past it is a PlantError."""
    k = KNOBS[name]
    edge = 0.0 if k.positive else k.low if k.low is not None else 0.0
    bad = [edge - 0.5] + ([0.0] if k.positive else []) + (
        [k.below] if k.below is not None else [])
    for v in bad:
        assert k.problem(v) is not None
        with pytest.raises(CosmosError):
            PlantConfig(**{k.field: v})
    assert k.problem(edge + 0.5 if not k.below else edge + 0.25) is None
    PlantConfig(**{k.field: edge + 0.5 if not k.below else edge + 0.25})


def test_a_command_line_value_and_its_unit() -> None:
    assert KNOBS["servo_rate"].parse("1000Hz") == 1000.0
    assert KNOBS["servo_rate"].parse("1000hz") == 1000.0
    assert KNOBS["k_env"].parse("5e5 N/m") == 5e5
    assert KNOBS["seed"].parse("3") == 3 and isinstance(KNOBS["seed"].parse("3"), int)
    assert KNOBS["noise"].problem(math.nan) is not None
    for name, text, words in [("servo_rate", "-5", "must be a positive number, got -5"),
                              ("servo_rate", "abc", "not a number: 'abc'"),
                              ("latency", "-1", "must be >= 0"),
                              ("latency", "1.5", "not a whole number"),
                              ("deadband", "1.5", "a fraction in [0, 1)"),
                              ("noise", "nan", "must be >= 0")]:
        with pytest.raises(KnobValueError, match=re.escape(words)):
            KNOBS[name].parse(text)


def test_config_kwargs_leave_a_knob_not_given_at_the_configs_default() -> None:
    plant, loop = config_kwargs({"k_env_N_m": 2e5, "noise_N": None, "latency_periods": 1,
                                 "servo_rate_hz": None})
    assert plant == {"k_env_N_m": 2e5} and loop == {"latency_periods": 1}
    assert KNOBS["friction"].to_config("off") is False
    assert KNOBS["sensor"].to_config("wrist").value == "wrist"
    assert KNOBS["robot"].to_config("ur5") == "ur5"


def test_the_docs_list_every_option_and_axis() -> None:
    """docs/run.md's options and docs/sweep.md's axes are the table's."""
    run = (ROOT / "docs" / "run.md").read_text(encoding="utf-8")
    sweep = (ROOT / "docs" / "sweep.md").read_text(encoding="utf-8")
    for k in KNOBS.values():
        if k.flag is not None:
            assert f"`{k.flag} " in run, f"docs/run.md has no {k.flag}"
        assert f"`{k.axis_name}`" in sweep, f"docs/sweep.md has no axis {k.axis_name}"

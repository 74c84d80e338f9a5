"""What a sweep runs: the script, its axes, the sampling (``points``), the per-run limits,
and each run's identity (``run_id``). Built and checked by ``validate.make_spec``."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from cosmos_lang.studies.sweep.axes import Axis, Value, format_value


@dataclass(frozen=True)
class SweepSpec:
    """What to run: the script, its axes, how to sample them, the per-run limits."""

    script: str
    """Path of the script (as given)."""
    text: str
    """The script's text (the runs use this, not the file: it may change meanwhile)."""
    axes: tuple[Axis, ...]
    sample: Literal["grid", "random"] = "grid"
    runs: int | None = None
    """Random sampling: the number of runs."""
    sample_seed: int = 0
    timeout_s: float | None = 120.0
    """Wall-clock limit of one run (a failed row ``timeout`` past it); None: no limit."""
    max_time_s: float | None = None
    """Simulated-time cap of one run (``SessionOptions.max_time_s``)."""
    fixed: tuple[tuple[str, Value], ...] = ()
    """Values of built-in axes held fixed for every run (``--set``-like options)."""

    def to_dict(self) -> dict[str, Any]:
        return {
            "script": self.script,
            "script_sha1": hashlib.sha1(self.text.encode()).hexdigest(),
            "axes": {a.name: a.text for a in self.axes},
            "values": {a.name: list(a.values) for a in self.axes},
            "sample": self.sample, "runs": self.runs, "sample_seed": self.sample_seed,
            "timeout_s": self.timeout_s, "max_time_s": self.max_time_s,
            "fixed": dict(self.fixed),
        }

    def points(self) -> list[dict[str, Value]]:
        """Every run's parameters, in order (grid: the last axis varies fastest)."""
        if self.sample == "grid":
            names = [a.name for a in self.axes]
            return [dict(zip(names, combo, strict=True))
                    for combo in itertools.product(*(a.values for a in self.axes))]
        import numpy as np

        rng = np.random.default_rng(self.sample_seed)
        out: list[dict[str, Value]] = []
        for _ in range(self.runs or 0):
            p: dict[str, Value] = {}
            for a in self.axes:
                p[a.name] = _draw(a, rng)
            out.append(p)
        return out


def _draw(a: Axis, rng: Any) -> Value:
    if a.interval is None:
        return a.values[int(rng.integers(len(a.values)))]
    lo, hi, unit, log = a.interval
    if a.info is not None and a.info.kind == "int":
        return int(rng.integers(int(lo), int(hi) + 1))
    v = float(math.exp(rng.uniform(math.log(lo), math.log(hi))) if log else rng.uniform(lo, hi))
    v = float(f"{v:.6g}")
    return format_value(v, unit) if a.is_text else v


def run_id(spec: SweepSpec, point: Mapping[str, Value]) -> str:
    """A run's identity: its script, parameters, fixed values and limits (12 hex digits)."""
    key = json.dumps({"script": hashlib.sha1(spec.text.encode()).hexdigest(),
                      "point": {k: point[k] for k in sorted(point)},
                      "fixed": dict(spec.fixed), "max_time_s": spec.max_time_s},
                     sort_keys=True, default=str)
    return hashlib.sha1(key.encode()).hexdigest()[:12]

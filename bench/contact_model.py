"""Figures 5 and 6 in simulation with the contact model the controller designs from off
by −50 % and +100 % (``cosmos run --contact FIT.json``: k_e scaled, the rest the
controller's own), beside the plant's exact model; prints the table of docs/servo.md.

    python3 bench/contact_model.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

OZ_N = 0.27801385
ROOT = Path(__file__).resolve().parents[1]
MODELS = (("plant (exact)", None), ("declared ×1", 1.0), ("−50 %", 0.5), ("+100 %", 2.0))


def run(tmp: Path, fig: str, extra: list[str]) -> dict[str, Any]:
    out = tmp / f"{fig}_{len(list(tmp.iterdir()))}.json"
    subprocess.run([sys.executable, "-m", "cosmos_lang.cli", "run", f"examples/{fig}.cos",
                    "-q", "--summary-json", str(out), *extra], cwd=ROOT,
                   capture_output=True, text=True, check=False)
    return dict(json.loads(out.read_text()))


def row(fig: str, label: str, k_e: float, d: dict[str, Any]) -> str:
    st = d["steps"]
    rise = [s["rise_time_s"] for s in st if s["rise_time_s"] is not None]
    over = [s["overshoot_pct"] for s in st if s["overshoot_pct"] is not None]
    err = [s["steady_state_error_N"] for s in st]
    cells = [fig, label, f"{k_e:.0f}",
             f"{max(rise) * 1e3:.1f}" if rise else "—",
             f"{max(over):.1f}" if over else "—",
             f"{max(err) / OZ_N:.3f}" if err else "—",
             f"{d['impact_peak_N'] / OZ_N:.1f}", str(d["bounces"]),
             "ok" if d["ok"] else f"fault {d['fault_kind']} line {d['fault_line']}"]
    return "| " + " | ".join(cells) + " |"


def main() -> int:
    rows = ["| figure | contact model | k_e N/m | rise ms (max) | overshoot % (max) | "
            "error oz (max) | impact peak oz | bounces | run |",
            "|---|---|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for fig in ("figure5", "figure6"):
            k_e = float(run(tmp, fig, [])["plant"]["k_effective_N_m"])
            for label, factor in MODELS:
                extra: list[str] = []
                if factor is not None:
                    fit = tmp / f"fit_{fig}_{factor}.json"
                    fit.write_text(json.dumps({"k_e_N_m": k_e * factor}))
                    extra = ["--contact", str(fit)]
                rows.append(row(fig, label, k_e * (factor or 1.0), run(tmp, fig, extra)))
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())

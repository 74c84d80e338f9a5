"""The generated campaign at scale (issue 9's targets), by hand:

    python bench/campaign.py --n 2000 --seed 1 --workers 1 --out campaign_out
    python bench/campaign.py --n 500 --start 500 --seed 1 --out campaign_out   # a chunk
    python bench/campaign.py --report-only --out campaign_out                  # re-render
    python bench/campaign.py --generator both --n 2000 --seed 1 --out camp2    # both generators
    python bench/campaign.py --n 2000 --features scene_slope,tool_peg --out sc  # a subset

Generates valid scripts (``--generator first``: tests/campaign/generator.py; ``docs``:
tests/campaign/generator_docs.py, written from docs/language.md alone, which also picks the
user arms of examples/robots; ``both``: each into OUT/first and OUT/docs, and OUT/report.md
with both), checks and runs each
in-process through ``Session`` (every ``--cli-every``-th also through ``python -m
cosmos_lang.cli check/run`` as a subprocess), classifies the outcome
(tests/campaign/classify.py), appends one JSON line per script to
OUT/results.jsonl (chunks and re-runs append: the last result per (seed, index)
counts) and writes OUT/report.json and OUT/report.md: counts by class, by servo
rate and sensor, the checker's warnings, the CLI sample, and one shortest
reproducer per class (``--shrink``: reduced line by line while it stays valid and
in its class). Every arm a script can select (``classify.language_arms``: all of
``runtime.robots.names()`` once the checker and the Session take one) takes its turn, 32 scripts
at a time (one full cycle of the documented rates × both sensors).
"""

from __future__ import annotations

import argparse
import collections
import json
import multiprocessing as mp
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from tests.campaign import generator_docs  # noqa: E402
from tests.campaign.classify import (  # noqa: E402
    CampaignScript,
    Result,
    against_targets,
    check,
    run_cli,
    run_script,
    shortest,
)
from tests.campaign.generator import Arm, generate_one  # noqa: E402

FAST_HZ = 200
"""Reproducers are also picked among scripts at this servo rate and above."""
CYCLE = 32
"""Scripts per arm turn: 16 servo choices (15 documented + the default) × 2 sensors."""


GENERATORS = ("first", "docs")


def arms(names: str, generator: str = "first") -> list[str]:
    from tests.campaign.classify import language_arms

    if names != "all":
        return names.split(",")
    return list(generator_docs.ARMS) if generator == "docs" else list(language_arms())


def script_for(seed: int, index: int, arm_names: list[str],
               generator: str = "first") -> CampaignScript:
    name = arm_names[(index // CYCLE) % len(arm_names)]
    if generator == "docs":
        return generator_docs.generate_one(index, seed, name)
    return generate_one(index, seed, Arm.of(name))


def arm_label(robot: str) -> str:
    """A user arm's descriptor path by its file's stem (``xarm7``), a built-in by name."""
    return Path(robot).stem if robot.endswith(".toml") else robot


def _work(job: tuple[int, int, list[str], float, int, str]) -> dict[str, Any]:
    seed, index, arm_names, cap, cli_every, generator = job
    s = script_for(seed, index, arm_names, generator)
    r = run_script(s, wall_cap_s=cap)
    if cli_every and index % cli_every == 0 and r.cls != "invalid":
        r.cli = run_cli(s, timeout_s=cap * 2 + 30)
        if not _agree(r.cls, r.cli.get("cls", "")):
            r.flags.append("cli_mismatch")
    d = r.to_json()
    d["seed"] = seed
    d["generator"] = generator
    d["features"] = list(s.features)
    return d


def _agree(cls: str, cli_cls: str) -> bool:
    fam = cls.split(":", 1)[0]
    if fam.startswith("ok"):
        return cli_cls == "ok"
    if fam == "fault":
        return cli_cls == "fault"
    return fam == cli_cls


def load(out: Path) -> list[dict[str, Any]]:
    path = out / "results.jsonl"
    if not path.exists():
        return []
    last: dict[tuple[int, int], dict[str, Any]] = {}
    for ln in path.read_text(encoding="utf-8").splitlines():
        if ln.strip():
            d = json.loads(ln)
            last[(d["seed"], d["index"])] = d
    return [last[k] for k in sorted(last)]


def shrink(script: CampaignScript, cls: str, cap: float,
           budget_s: float = 90.0) -> CampaignScript:
    """Drop lines one at a time while the script stays valid, sensible (no warning it
    did not have: a `torque` without its contact is not what the user wrote) and in its
    class."""
    t0 = time.perf_counter()
    lines = script.text.splitlines()
    n_warn = len(check(script)[1])
    changed = True
    while changed and time.perf_counter() - t0 < budget_s:
        changed = False
        for i in range(len(lines) - 1, 0, -1):  # keep the header comment
            if time.perf_counter() - t0 > budget_s:
                break
            if "contact" in lines[i] or lines[i].lstrip().startswith(("robot", "sensor")):
                continue  # what a force presses against; the arm and sensor it is about
            trial = lines[:i] + lines[i + 1:]
            cand = replace(cast(Any, script), text="\n".join(trial) + "\n")
            ok, diags = check(cand)
            if not ok or len(diags) > n_warn:
                continue
            if run_script(cand, wall_cap_s=cap).cls == cls:
                lines, changed = trial, True
    return cast(CampaignScript, replace(cast(Any, script), text="\n".join(lines) + "\n"))


def _shrink_job(job: tuple[int, int, list[str], str, str, float, float]) -> dict[str, Any]:
    seed, index, arm_names, generator, cls, cap, budget = job
    s = script_for(seed, index, arm_names, generator)
    small = shrink(s, cls, cap, budget_s=budget)
    again = run_script(small, wall_cap_s=cap)
    return {"seed": seed, "index": index, "generator": generator, "cls": cls,
            "text": s.text, "shrunk": small.text, "shrunk_cls": again.cls,
            "shrunk_line": again.line, "shrunk_detail": again.detail,
            "shrunk_flags": again.flags, "robot": arm_label(s.robot), "sensor": s.sensor,
            "servo_hz": s.servo_hz}


def shrink_violations(out: Path, rows: list[dict[str, Any]], arm_names: list[str],
                      generator: str, cap: float, workers: int, budget_s: float,
                      indices: set[int] | None = None) -> list[dict[str, Any]]:
    """Shrink every script against the targets (or those of ``indices``) into
    OUT/violations.jsonl (one line each: the script, its shrunk form and how that ran)."""
    results = [Result.from_json(d) for d in rows]
    jobs = [(d["seed"], r.index, arm_names, generator, r.cls, cap, budget_s)
            for r, d in zip(results, rows, strict=True)
            if (r.index in indices if indices is not None else against_targets(r))]
    done: list[dict[str, Any]] = []
    pool = mp.Pool(workers) if workers > 1 else None
    it: Any = pool.imap_unordered(_shrink_job, jobs) if pool else map(_shrink_job, jobs)
    with (out / "violations.jsonl").open("a", encoding="utf-8") as fh:
        for k, d in enumerate(it, 1):
            fh.write(json.dumps(d) + "\n")
            fh.flush()
            done.append(d)
            print(f"[shrunk {k}/{len(jobs)}] script {d['index']} {d['cls']} -> "
                  f"{d['shrunk_cls']} ({d['shrunk'].count(chr(10))} lines)", flush=True)
    if pool:
        pool.close()
        pool.join()
    return done


def report(out: Path, rows: list[dict[str, Any]], arm_names: list[str], do_shrink: bool,
           cap: float, command: str, generator: str = "first") -> dict[str, Any]:
    results = [Result.from_json(d) for d in rows]
    seeds = {d["seed"] for d in rows}
    by_cls = collections.Counter(r.cls for r in results)
    by_rate: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    by_sensor: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    by_robot: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    flags = collections.Counter(f for r in results for f in r.flags)
    # issue 9.2: a rate may fault if `check` said so in advance (a warning at `rates`)
    unwarned = collections.Counter(r.cls for r in results if "rates_warned" not in r.flags)
    silent = collections.Counter(r.cls for r in results if "check_warned" not in r.flags)
    warns = collections.Counter(w.split(": ", 1)[-1][:90] for r in results for w in r.warnings)
    for r in results:
        by_rate[str(r.servo_hz or "default")][r.cls] += 1
        by_sensor[r.sensor][r.cls] += 1
        by_robot[arm_label(r.robot)][r.cls] += 1
    by_feature: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    for r, d in zip(results, rows, strict=True):
        for f in d.get("features", ()):
            by_feature[f][r.cls] += 1
    violations = [_violation(r, d) for r, d in zip(results, rows, strict=True)
                  if against_targets(r)]
    cli = [r for r in results if r.cli]
    cli_cls = collections.Counter(r.cli.get("cls", "?") for r in cli if r.cli)
    mismatches = [r for r in cli if "cli_mismatch" in r.flags]
    # shortest reproducer per class (scripts regenerated from seed and index)
    scripts = {(d["seed"], d["index"]): script_for(d["seed"], d["index"], arm_names, generator)
               for d in rows if d["cls"] != "ok"}
    repro: dict[str, dict[str, Any]] = {}
    for seed in sorted(seeds):
        sub = [r for r, d in zip(results, rows, strict=True) if d["seed"] == seed and
               r.cls != "ok"]
        by_seed = {i: s for (sd, i), s in scripts.items() if sd == seed}
        best = shortest(sub, by_seed)
        # and the shortest at the rates the paper used and above (the low rates share
        # one cause and would hide the others)
        fast = shortest([r for r in sub if (r.servo_hz or 500) >= FAST_HZ], by_seed)
        best.update({f"{cls} (servo ≥ {FAST_HZ} Hz)": r for cls, r in fast.items()})
        for cls, r in best.items():
            s = scripts[(seed, r.index)]
            old = repro.get(cls)
            if old is None or s.lines < old["lines"]:
                repro[cls] = {"seed": seed, "index": r.index, "lines": s.lines,
                              "text": s.text, "detail": r.detail, "line": r.line,
                              "sensor": r.sensor, "servo_hz": r.servo_hz,
                              "robot": arm_label(r.robot),
                              "flags": r.flags}
    if do_shrink:
        for cls, rp in repro.items():
            s = script_for(rp["seed"], rp["index"], arm_names, generator)
            small = shrink(s, cls.split(" (")[0], cap)
            again = run_script(small, wall_cap_s=cap)
            rp.update({"shrunk": small.text, "shrunk_detail": again.detail,
                       "shrunk_line": again.line})
    summary = {
        "command": command, "generator": generator, "n": len(results),
        "seeds": sorted(seeds), "robots": [arm_label(a) for a in arm_names],
        "counts": dict(by_cls.most_common()), "flags": dict(flags.most_common()),
        "counts_unwarned": dict(unwarned.most_common()),
        "counts_silent": dict(silent.most_common()),
        "by_servo_rate": {k: dict(v) for k, v in by_rate.items()},
        "by_sensor": {k: dict(v) for k, v in by_sensor.items()},
        "by_robot": {k: dict(v) for k, v in by_robot.items()},
        "by_feature": {k: dict(v) for k, v in by_feature.items()},
        "violations": violations,
        "warnings": dict(warns.most_common(30)),
        "cli": {"n": len(cli), "classes": dict(cli_cls), "mismatches": [
            {"index": r.index, "in_process": r.cls, "cli": r.cli} for r in mismatches]},
        "wall_s": sum(r.wall_s for r in results), "sim_s": sum(r.sim_s for r in results),
        "reproducers": repro,
    }
    (out / "report.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    (out / "report.md").write_text(_markdown(summary), encoding="utf-8")
    return summary


def _violation(r: Result, d: dict[str, Any]) -> dict[str, Any]:
    return {"index": r.index, "seed": d["seed"], "cls": r.cls, "line": r.line,
            "detail": r.detail, "robot": arm_label(r.robot), "sensor": r.sensor,
            "servo_hz": r.servo_hz, "features": d.get("features", [])}


def _markdown(s: dict[str, Any]) -> str:
    out = [f"# Campaign report ({s['n']} scripts, generator {s.get('generator', 'first')}, "
           f"seeds {s['seeds']}, robots {s['robots']})",
           "", f"Command: `{s['command']}`", "",
           f"Simulated {s['sim_s']:.0f} s in {s['wall_s']:.0f} s of wall time.", "",
           "## Counts by class", "",
           "(unwarned: no warning at the script's `rates` line, i.e. `check` did not say in "
           "advance that the rate cannot serve; silent: no warning at all)", "",
           "| class | n | % | unwarned | silent |", "|---|---:|---:|---:|---:|"]
    for k, v in s["counts"].items():
        out.append(f"| {k} | {v} | {100 * v / max(s['n'], 1):.1f} | "
                   f"{s.get('counts_unwarned', {}).get(k, 0)} | "
                   f"{s.get('counts_silent', {}).get(k, 0)} |")
    out += ["", "Flags: " + (", ".join(f"{k} {v}" for k, v in s["flags"].items()) or "none"),
            "", "## By servo rate (Hz)", ""]
    classes = list(s["counts"])
    out.append("| rate | " + " | ".join(classes) + " |")
    out.append("|---|" + "---:|" * len(classes))

    def key(r: str) -> float:
        return -float(r) if r != "default" else 1.0

    for rate in sorted(s["by_servo_rate"], key=key):
        c = s["by_servo_rate"][rate]
        out.append(f"| {rate} | " + " | ".join(str(c.get(k, 0)) for k in classes) + " |")
    for title, tab in (("sensor", s["by_sensor"]), ("robot", s["by_robot"])):
        out += ["", f"## By {title}", "", f"| {title} | " + " | ".join(classes) + " |",
                "|---|" + "---:|" * len(classes)]
        for name, c in sorted(tab.items()):
            out.append(f"| {name} | " + " | ".join(str(c.get(k, 0)) for k in classes) + " |")
    feats = s.get("by_feature", {})
    if feats:
        out += ["", "## By feature (a script counts under each of its features)", "",
                "| feature | n | " + " | ".join(classes) + " |",
                "|---|---:|" + "---:|" * len(classes)]
        for name, c in sorted(feats.items()):
            out.append(f"| {name} | {sum(c.values())} | "
                       + " | ".join(str(c.get(k, 0)) for k in classes) + " |")
    viol = s.get("violations", [])
    out += ["", f"## Against the targets ({len(viol)} scripts)", "",
            "(a fault `check` gave no warning for, a run off its set-point that did not say so, "
            "and every traceback, hang, NaN, unlocated error or check/run disagreement)", ""]
    for v in viol:
        out.append(f"- script {v['index']} ({v['robot']}, {v['sensor']}, servo "
                   f"{v['servo_hz'] or 'default'} Hz): {v['cls']} at line {v['line']}: "
                   f"{v['detail'][:160]}")
    out += ["", "## Checker warnings on generated scripts", ""]
    out += [f"- {v} × {k}" for k, v in s["warnings"].items()] or ["none"]
    cli = s["cli"]
    out += ["", f"## CLI sample ({cli['n']} scripts through `python -m cosmos_lang.cli`)", "",
            "Classes: " + ", ".join(f"{k} {v}" for k, v in cli["classes"].items()),
            f"Disagreements with the in-process run: {len(cli['mismatches'])}"]
    for m in cli["mismatches"][:10]:
        out.append(f"- script {m['index']}: in-process {m['in_process']}, CLI {m['cli']}")
    out += ["", "## One shortest reproducer per class", ""]
    for cls, rp in sorted(s["reproducers"].items()):
        out += [f"### {cls}", "",
                f"seed {rp['seed']} script {rp['index']} ({rp['robot']}, {rp['sensor']}, "
                f"servo {rp['servo_hz'] or 'default'} Hz); line {rp['line']}: {rp['detail']}",
                "", "```", rp["text"].rstrip(), "```", ""]
        if rp.get("shrunk"):
            out += [f"Shrunk (line {rp.get('shrunk_line')}: {rp.get('shrunk_detail')}):", "",
                    "```", rp["shrunk"].rstrip(), "```", ""]
    return "\n".join(out) + "\n"


def _cell(r: Result) -> str:
    c = r.cls.replace("fault:", "F:").replace("ok_force_off", "off")
    c += f"@{r.line}" if r.line and r.cls != "ok" else ""
    return c + (" w" if "rates_warned" in r.flags else "")


def _probes(repros: bool, matrix: bool) -> int:
    from tests.campaign import repros as probes

    if repros:
        for name, r in probes.run_repros().items():
            print(f"{name:28s} {r.cls:24s} {r.line or '':>3} {r.detail[:100]} "
                  f"{' '.join(r.flags)}", flush=True)
    if matrix:
        print("(w: check warned at the rates line)")
        print("rate  sensor " + " ".join(f"{k:18s}" for k in probes.PROBES))
        for rate in probes.RATES:
            for sensor in ("finger", "wrist"):
                row = probes.matrix_row(rate, sensor)
                print(f"{rate:5d} {sensor:6s} " + " ".join(f"{_cell(r):18s}"
                                                          for r in row.values()), flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=200)
    p.add_argument("--start", type=int, default=0, help="first script index (chunks)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", default="campaign_out")
    p.add_argument("--robots", default="all", help="'all' or a comma list of arm names")
    p.add_argument("--cli-every", type=int, default=50,
                   help="every N-th script also through the CLI (0: none)")
    p.add_argument("--wall-cap", type=float, default=60.0, help="wall seconds per run")
    p.add_argument("--shrink", action="store_true", help="shrink the reproducers")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--repros", action="store_true",
                   help="run FINDINGS.md's shrunk reproducers once each and print a table")
    p.add_argument("--matrix", action="store_true",
                   help="run the rate-probe matrix (every documented rate × both sensors)")
    p.add_argument("--generator", choices=(*GENERATORS, "both"), default="first",
                   help="the first generator, the docs generator (written from "
                        "docs/language.md alone), or both (into OUT/first and OUT/docs)")
    p.add_argument("--shrink-violations", action="store_true",
                   help="shrink every script against the targets into OUT/violations.jsonl "
                        "(with --report-only: from the results already there)")
    p.add_argument("--indices", default="",
                   help="with --shrink-violations: a comma list of script indices instead")
    p.add_argument("--shrink-budget", type=float, default=90.0,
                   help="wall seconds per shrunk script")
    p.add_argument("--features", default="",
                   help="a comma list of feature tags (scene_slope, tool_peg, ...): run only "
                        "the scripts of --start/--n that have one of them")
    a = p.parse_args(argv)
    if a.repros or a.matrix:
        return _probes(a.repros, a.matrix)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    gens = list(GENERATORS) if a.generator == "both" else [a.generator]
    outs = {g: (out / g if a.generator == "both" else out) for g in gens}
    arm_names = {g: arms(a.robots, g) for g in gens}
    command = "python bench/campaign.py " + " ".join(argv if argv is not None else sys.argv[1:])
    if not a.report_only:
        # both generators' scripts interleaved: the pool stays busy and each generator's
        # results grow together
        jobs = [(a.seed, i, arm_names[g], a.wall_cap, a.cli_every, g)
                for i in range(a.start, a.start + a.n) for g in gens]
        wanted = {f for f in a.features.split(",") if f}
        if wanted:
            jobs = [j for j in jobs if wanted & set(script_for(j[0], j[1], j[2], j[5]).features)]
        t0 = time.perf_counter()
        counts: dict[str, collections.Counter[str]] = {g: collections.Counter() for g in gens}
        for o in outs.values():
            o.mkdir(parents=True, exist_ok=True)
        handles = {g: (outs[g] / "results.jsonl").open("a", encoding="utf-8") for g in gens}
        try:
            it: Any
            pool = mp.Pool(a.workers) if a.workers > 1 else None
            it = pool.imap_unordered(_work, jobs) if pool else map(_work, jobs)
            for k, d in enumerate(it, 1):
                fh = handles[d["generator"]]
                fh.write(json.dumps(d) + "\n")
                fh.flush()
                counts[d["generator"]][d["cls"]] += 1
                if k % 50 == 0 or k == len(jobs):
                    print(f"[{k}/{len(jobs)} {time.perf_counter() - t0:.0f} s] " + "; ".join(
                        f"{g}: " + ", ".join(f"{c} {v}" for c, v in counts[g].most_common())
                        for g in gens), flush=True)
            if pool:
                pool.close()
                pool.join()
        finally:
            for fh in handles.values():
                fh.close()
    summaries = {}
    for g in gens:
        rows = load(outs[g])
        s = summaries[g] = report(outs[g], rows, arm_names[g], a.shrink, a.wall_cap, command, g)
        print(f"\n{g}: {s['n']} scripts in {outs[g]}/results.jsonl:")
        for k, v in s["counts"].items():
            print(f"  {k:32s} {v:5d}")
        print(f"  against the targets: {len(s['violations'])}")
        print(f"report: {outs[g]}/report.md, {outs[g]}/report.json")
        if a.shrink_violations:
            idx = {int(v) for v in a.indices.split(",") if v} or None
            shrink_violations(outs[g], rows, arm_names[g], g, a.wall_cap, a.workers,
                              a.shrink_budget, idx)
    if a.generator == "both":
        text = "\n".join((outs[g] / "report.md").read_text(encoding="utf-8") for g in gens)
        (out / "report.md").write_text(text, encoding="utf-8")
        print(f"both: {out}/report.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())

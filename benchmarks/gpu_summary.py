"""The GPU check's key numbers from its results folder: python3 benchmarks/gpu_summary.py RESULTS [START_EPOCH]

Reads what benchmarks/gpu_check.sh left in RESULTS (steps.tsv, throughput_*.json, contact_overhead_*.json,
headline_*_summary.json, tests_*.xml), prints a short report and writes RESULTS/summary.json. Standard library only;
a missing file (a step that failed or was cut by the deadline) shows as missing, never as a number.
"""

from __future__ import annotations

import glob
import json
import os
import sys
import time
import xml.etree.ElementTree as ET


def load(path):
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def steps(res):
    out = {}
    try:
        with open(os.path.join(res, "steps.tsv")) as fh:
            for line in fh.read().splitlines()[1:]:
                name, rc, wall = line.split("\t")
                out[name] = {"rc": rc, "wall_s": float(wall)}
    except OSError:
        pass
    return out


def throughput(res):
    """Element-updates/s per (element, element count) and device, from every throughput_*.json."""
    rates = {}
    for path in sorted(glob.glob(os.path.join(res, "throughput_*.json"))):
        data = load(path) or {}
        for r in data.get("records", []):
            key = (r["element"], r["label"], r["elements"])
            dev = "cpu" if r["device"] == "cpu" else "cuda"
            entry = rates.setdefault(key, {})
            entry[dev] = r["element_updates_per_s"]
            entry[dev + "_graph"] = r["graph_element_updates_per_s"]
            if r.get("baseline_element_updates_per_s"):
                entry["scipy_cpu"] = r["baseline_element_updates_per_s"]
            entry[dev + "_step_us"] = r["step_s"] * 1e6
    rows = []
    for (element, label, n), e in sorted(rates.items(), key=lambda kv: (kv[0][0], kv[0][2])):
        row = {"element": element, "label": label, "elements": n, **e}
        if e.get("cuda") and e.get("cpu"):
            row["cuda_over_cpu"] = e["cuda"] / e["cpu"]
        if e.get("cuda") and e.get("scipy_cpu"):
            row["cuda_over_scipy"] = e["cuda"] / e["scipy_cpu"]
        rows.append(row)
    return rows


def tests(res):
    out = {}
    for path in sorted(glob.glob(os.path.join(res, "tests_*.xml"))):
        try:
            root = ET.parse(path).getroot()
        except (OSError, ET.ParseError):
            continue
        suite = root if root.tag == "testsuite" else root.find("testsuite")
        n = {k: int(suite.get(k, 0)) for k in ("tests", "failures", "errors", "skipped")}
        n["passed"] = n["tests"] - n["failures"] - n["errors"] - n["skipped"]
        n["time_s"] = float(suite.get("time", 0.0))
        n["failed_names"] = [f"{c.get('classname')}::{c.get('name')}" for c in suite.iter("testcase")
                             if c.find("failure") is not None or c.find("error") is not None]
        out[os.path.basename(path)[:-4]] = n
    return out


def headline(res):
    out = {}
    for path in sorted(glob.glob(os.path.join(res, "headline_*_summary.json"))):
        s = load(path) or {}
        name = os.path.basename(path)[len("headline_"):-len("_summary.json")]
        out[name] = {k: s.get(k) for k in ("steps", "dt_s", "wall_s", "steps_per_s", "energy_balance_error",
                                            "max_penetration_m", "device")}
    return out


def contact(res):
    out = []
    for path in sorted(glob.glob(os.path.join(res, "contact_overhead_*.json"))):
        for r in (load(path) or {}).get("records", []):
            out.append({k: r[k] for k in ("device", "sliding", "crack_fraction", "elements", "step_no_contact_s",
                                           "step_contact_s", "contact_extra_per_step", "run_contact_extra_per_step")})
    return out


def fmt(x, spec=".3g"):
    return "—" if x is None else format(x, spec)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    res = argv[0]
    summary = {"steps": steps(res), "throughput": throughput(res), "tests": tests(res), "headline": headline(res),
               "contact_overhead": contact(res)}
    if len(argv) > 1:
        summary["check_wall_s"] = time.time() - float(argv[1])
    print("== summary" + (f" (check {summary['check_wall_s']:.0f} s)" if "check_wall_s" in summary else ""))
    for name, s in summary["steps"].items():
        print(f"  step {name:24s} rc {s['rc']:>7s} {s['wall_s']:7.1f} s")
    for name, t in summary["tests"].items():
        cut = summary["steps"].get(name, {}).get("rc") == "124"
        t["cut_by_deadline"] = cut
        print(f"  {name}: {t['passed']} passed, {t['failures']} failed, {t['errors']} errors, {t['skipped']} skipped "
              f"in {t['time_s']:.0f} s" + (" (stopped at its deadline: these are the tests that ran)" if cut else "")
              + "".join(f"\n    FAILED {n}" for n in t["failed_names"]))
    if summary["throughput"]:
        print("  throughput, element-updates/s (launched one by one; graph: replayed from captured graphs):")
        print(f"    {'element':7s} {'mesh':10s} {'elements':>9s} {'cuda':>9s} {'graph':>9s} {'cpu':>9s} {'graph':>9s} "
              f"{'scipy':>9s} {'cuda/cpu':>8s} {'cuda/scipy':>10s}")
        for r in summary["throughput"]:
            print(f"    {r['element']:7s} {r['label']:10s} {r['elements']:9d} {fmt(r.get('cuda')):>9s} "
                  f"{fmt(r.get('cuda_graph')):>9s} {fmt(r.get('cpu')):>9s} {fmt(r.get('cpu_graph')):>9s} "
                  f"{fmt(r.get('scipy_cpu')):>9s} {fmt(r.get('cuda_over_cpu'), '.1f'):>8s} "
                  f"{fmt(r.get('cuda_over_scipy'), '.1f'):>10s}")
    for name, h in summary["headline"].items():
        whole = summary["steps"].get(f"headline_{name}", {}).get("wall_s")
        print(f"  headline on {name}: {h['steps']} steps in {fmt(h['wall_s'], '.1f')} s "
              f"({fmt(h['steps_per_s'], '.0f')} steps/s; the whole command {fmt(whole, '.1f')} s with start-up, mesh "
              f"and kernel loading), energy balance error {fmt(h['energy_balance_error'], '.2e')}")
    for c in summary["contact_overhead"]:
        print(f"  contact on {c['device']} ({c['sliding']} sliding, {c['crack_fraction']:.0%} crack, {c['elements']} "
              f"elements): step {c['step_no_contact_s'] * 1e6:.1f} → {c['step_contact_s'] * 1e6:.1f} µs, "
              f"+{c['contact_extra_per_step']:.0%} bare, +{c['run_contact_extra_per_step']:.0%} in a run")
    with open(os.path.join(res, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Evidence behind SNAC-NDI's and the bias corrector's defaults (docs/interpretation.md, sections 9-12).

Flies shipped scenarios with one setting changed and prints Jperf (Eq. 42) and an oscillation
measure over the last 10 s: peak-to-peak of theta (deg) and of the elevator command (deg), and
the number of crossings of their means. "osc" marks a sustained oscillation by the working
criterion of the default verdicts: theta p2p > 0.1 deg or elevator-command p2p > 0.5 deg, with at
least 4 crossings of the mean.

    python benchmarks/snac_ndi_scan.py gain-rule [--floor F]  # rule x bound, paper's 9 cases + nominal ones
    python benchmarks/snac_ndi_scan.py inverse        # NDI exact vs approximate inverse (Eq. 33)
    python benchmarks/snac_ndi_scan.py correctors     # +abc (achieved controls) vs +abc_desired (Eq. 39)
    python benchmarks/snac_ndi_scan.py table [--plant jsbsim]   # every shipped scenario, as shipped
    python benchmarks/snac_ndi_scan.py dispersed [--plant jsbsim]  # failures 0.4-0.9 at 2-10 s, steps +-

Analytic plant unless ``--plant jsbsim``; each run is a full scenario (0.5-1 s analytic).
"""
from __future__ import annotations

import argparse
import copy
import math
import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from aircraft_models.aircraft import load_aircraft  # noqa: E402  (after the sys.path entry above)
from harness.judge.cost import jperf  # noqa: E402
from harness.run import desired_point, run_scenario  # noqa: E402
from harness.scenario import parse_scenario  # noqa: E402

PAPER = ["table3_row1", "table3_row2", "table3_row3", "table3_row4", "velocity_step", "pitch_step_bad_gains",
         "engine_fail", "elevator_fail", "cm_alpha_error"]
NOMINAL = ["pitch_doublet", "velocity_doublet", "offset_regulation"]
FAILURES = {"engine_fail", "elevator_fail", "cm_alpha_error"}


def raw(name: str) -> dict:
    return yaml.safe_load((ROOT / "scenarios" / f"{name}.yaml").read_text())


def merge(base: dict, change: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in change.items():
        out[k] = merge(out[k], v) if v and isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def oscillation(run, window_s: float = 10.0) -> dict:
    """Peak-to-peak and mean crossings of theta and the elevator command over the last window."""
    if run.status != "ok" or len(run.t) < 2:
        return {"theta_p2p": math.nan, "elev_p2p": math.nan, "crossings": 0, "osc": True}
    m = run.t >= run.t[-1] - window_s
    out = {}
    crossings = []
    for key, ch in (("theta_p2p", "theta_deg"), ("elev_p2p", "elevator_cmd_deg")):
        v = run.channels[ch][m]
        out[key] = float(v.max() - v.min())
        d = np.sign(v - v.mean())
        d = d[d != 0]
        crossings.append(int(np.count_nonzero(d[1:] != d[:-1])))
    out["crossings"] = max(crossings)
    out["osc"] = bool((out["theta_p2p"] > 0.1 or out["elev_p2p"] > 0.5) and out["crossings"] >= 4)
    return out


def tracking_jperf(run, outcome, plant: str) -> float:
    """Eq. (42) with the desired values following the command schedule (the steady state at each
    segment's commanded outputs) instead of the final command's: what a doublet should be scored by."""
    sc = outcome.scenario
    aircraft = load_aircraft(sc.jsbsim_aircraft if plant == "jsbsim" else sc.aircraft)
    ref_U, ref_th = run.channels["U_ref_fps"], run.channels["theta_ref_deg"]
    edges = [0] + [i for i in range(1, len(run.t)) if ref_U[i] != ref_U[i - 1] or ref_th[i] != ref_th[i - 1]]
    edges.append(len(run.t))
    total = 0.0
    sig = run.cost_signals()
    for a, b in zip(edges[:-1], edges[1:]):
        d = desired_point(aircraft, outcome.plant_trim, float(ref_U[a]), math.radians(ref_th[a]),
                          sc.model_copy(update={"cost_reference": type(sc.cost_reference)()}), plant)
        hi = min(b + 1, len(run.t))
        total += jperf(run.t[a:hi], sig[a:hi], d)
    return total


def fly(raw_sc: dict, plant: str | None = None) -> dict:
    """controller -> (Jperf, oscillation measure, run, tracking Jperf)."""
    sc = parse_scenario(raw_sc, raw_sc["name"])
    out = {}
    outcome = run_scenario(sc, plant)
    for r in outcome.runs:
        J = r.info.get("jperf", math.nan)
        Jt = tracking_jperf(r, outcome, plant or sc.plant) if r.status == "ok" and len(sc.commands) > 1 else J
        out[r.controller] = (J, oscillation(r), r, Jt)
    return out


def fmt(J: float, o: dict) -> str:
    flag = " OSC" if o["osc"] else ""
    return f"{J:.4g} ({o['theta_p2p']:.3g}/{o['elev_p2p']:.3g}/{o['crossings']}){flag}"


def gain_rule(args) -> None:
    rules = [("reject", 0.5), ("reject", 2.0), ("clip", 0.1), ("clip", 0.2), ("clip", 0.5), ("clip", 1.0),
             ("clip", 2.0)]
    floor = args.floor
    print("Jperf of SNAC-NDI (adaptive '+abc' on the failure cases; tracking Jperf on doublets) per gain-change rule; "
          "(theta p2p deg / elevator cmd p2p deg / crossings) over the last 10 s\n")
    print("| case | paper | " + " | ".join(f"{r} {b}" for r, b in rules) + " |")
    print("|---" * (len(rules) + 2) + "|")
    for name in PAPER + NOMINAL:
        base = raw(name)
        ctrl = "snac_ndi+abc" if name in FAILURES else "snac_ndi"
        paper = base.get("paper_jperf", {}).get(ctrl.replace("+abc", "+abc"))
        cells = []
        for rule, bound in rules:
            res = fly(merge(base, {"controllers": [ctrl], "paper_jperf": {}, "paper_notes": {},
                                   "snac_ndi": {"gain_change": {"rule": rule, "max_per_step": bound},
                                                "min_gains": {"ku": 0.2 * floor, "kq": floor,
                                                              "ktheta": 2 * floor}}}), args.plant)
            J, o, _, Jt = res[ctrl]
            cells.append(fmt(Jt, o))
        print(f"| {name} ({ctrl}) | {paper if paper else '-'} | " + " | ".join(cells) + " |", flush=True)


def inverse(args) -> None:
    print("| case | controller | paper | exact | approximate |\n|---|---|---|---|---|")
    for name in PAPER + NOMINAL:
        base = raw(name)
        ctrls = [c for c in base["controllers"] if c.startswith("ndi")] or ["ndi"]
        res = {inv: fly(merge(base, {"controllers": ctrls, "paper_jperf": {}, "paper_notes": {},
                                     "ndi": {"inverse": inv}}), args.plant) for inv in ("exact", "approximate")}
        for c in ctrls:
            paper = base.get("paper_jperf", {}).get(c)
            print(f"| {name} | {c} | {paper or '-'} | {fmt(res['exact'][c][3], res['exact'][c][1])} | "
                  f"{fmt(res['approximate'][c][3], res['approximate'][c][1])} |", flush=True)


def correctors(args) -> None:
    print("| case | controller | +abc (achieved controls) | +abc_desired (Eq. 39 as written) |\n|---|---|---|---|")
    for name in NOMINAL + ["engine_fail", "elevator_fail", "cm_alpha_error"]:
        base = raw(name)
        ctrls = []
        for c in ("ndi", "snac_ndi", "snac_ndi_sensed"):
            ctrls += [c + "+abc", c + "+abc_desired"]
        res = fly(merge(base, {"controllers": ctrls, "paper_jperf": {}, "paper_notes": {}}), args.plant)
        for c in ("ndi", "snac_ndi", "snac_ndi_sensed"):
            print(f"| {name} | {c} | {fmt(res[c + '+abc'][3], res[c + '+abc'][1])} | "
                  f"{fmt(res[c + '+abc_desired'][3], res[c + '+abc_desired'][1])} |", flush=True)


def table(args) -> None:
    print("| case | controller | paper | Jperf | tracking Jperf | theta p2p deg | elev cmd p2p deg | crossings "
          "| sustained |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in PAPER + NOMINAL:
        base = raw(name)
        if args.plant == "jsbsim":
            base = merge(base, {"paper_jperf": {}, "paper_notes": {}})
        res = fly(base, args.plant)
        for c, (J, o, r, Jt) in res.items():
            paper = base.get("paper_jperf", {}).get(c) if args.plant != "jsbsim" else None
            print(f"| {name} | {c} | {paper or '-'} | {J:.4g} | {Jt:.4g} | {o['theta_p2p']:.3g} | "
                  f"{o['elev_p2p']:.3g} | "
                  f"{o['crossings']} | {'YES' if o['osc'] else 'no'}{'' if r.status == 'ok' else ' ' + r.status} |",
                  flush=True)


def dispersed(args) -> None:
    """Small loops of dispersed cases: each failure at 0.4/0.65/0.9 with onsets 2/6/10 s, and pitch and
    velocity steps of both signs; counts runs with a sustained oscillation or a non-ok status."""
    ctrls = ["ndi+abc", "snac_ndi+abc", "snac_ndi_sensed+abc"]
    cases = []
    for name, kind in (("engine_fail", "thrust_scale"), ("elevator_fail", "elevator_scale"),
                       ("cm_alpha_error", "cm_alpha_estimate")):
        for factor in (0.4, 0.65, 0.9):
            for onset in (2.0, 6.0, 10.0):
                cases.append((f"{name} {factor}@{onset}", merge(raw(name), {
                    "failures": [{"kind": kind, "factor": factor, "after_s": onset}], "duration_s": 30,
                    "cost_reference": {}})))
    for ch, size in (("theta", 2.0), ("theta", -2.0), ("U", 15.0), ("U", -15.0)):
        cases.append((f"step {ch} {size:+g}", merge(raw("pitch_doublet"), {
            "commands": [{"channel": ch, "time_s": 1.0, "size": size}], "duration_s": 30})))
    tally = {c: [0, 0, 0] for c in ctrls + ["ndi", "snac_ndi"]}  # runs, bad, snac_ndi <= ndi
    print("| case | " + " | ".join(ctrls) + " |\n|---" * 1 + "|---" * len(ctrls) + "|")
    for label, sc in cases:
        sc = merge(sc, {"controllers": ctrls + (["ndi", "snac_ndi"] if label.startswith("step") else []),
                        "paper_jperf": {}, "paper_notes": {}})
        sc["name"] = "dispersed"
        res = fly(sc, args.plant)
        for c, (_J, o, r, _) in res.items():
            tally[c][0] += 1
            tally[c][1] += int(o["osc"] or r.status != "ok")
        if "snac_ndi" in res:
            tally["snac_ndi"][2] += int(res["snac_ndi"][0] <= res["ndi"][0])
        print(f"| {label} | " + " | ".join(fmt(*res[c][:2]) for c in ctrls) + " |", flush=True)
    for c, (n, bad, better) in tally.items():
        if n:
            extra = f", Jperf <= ndi's in {better}/{n}" if c == "snac_ndi" else ""
            print(f"{c}: {n - bad}/{n} settled and ok{extra}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=["gain-rule", "inverse", "correctors", "table", "dispersed"])
    p.add_argument("--plant", choices=["analytic", "jsbsim"], default=None)
    p.add_argument("--floor", type=float, default=0.5,
                   help="gain-rule: snac_ndi.min_gains as this fraction of 0.2/1/2 (0: the paper's k > 0)")
    args = p.parse_args()
    {"gain-rule": gain_rule, "inverse": inverse, "correctors": correctors, "table": table,
     "dispersed": dispersed}[args.what](args)


if __name__ == "__main__":
    main()

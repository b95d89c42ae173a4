"""Build every HTML report the harness writes from small runs and screenshot each in headless Chromium, so
that a person looks at what a reader sees (issue 26): overlapping titles, unlabelled axes, walls of text.

Reports: the campaign report (a 24-sample thrust-failure campaign), the fidelity report (a short velocity
step, one open-loop grid point, one doublet point), the regress page (a one-scenario suite whose gain is
changed after its baseline was written, so a case moves), the reproduction report (a shortened paper case
with its notes) and the falsification report (a random search of 8 simulations). Each page is shot at
1400 px wide and cut into tiles of ``--tile`` px (``NAME_1.png``, ...); a page with folded sections
(``<details>``) is shot a second time unfolded (``NAME_open_1.png``...).

    python benchmarks/screenshot_reports.py [--out runs/report_screenshots] [--only campaign,regress]

Needs ``chromium`` on the PATH. The reports are built in a temporary directory; the PNGs go to ``--out``,
a directory this script made (it refuses one it did not). Takes about 3-6 minutes on 2 busy cores, mostly
flying; each report's time is printed as it is done.
"""
from __future__ import annotations

import argparse
import copy
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
MARKER = ".screenshot_reports"
WIDTH = 1400


def _short(name: str, duration_s: float, **changes) -> dict:
    """A shipped scenario, shortened (and changed), as a mapping."""
    doc = yaml.safe_load((ROOT / "scenarios" / f"{name}.yaml").read_text())
    doc["duration_s"] = duration_s
    doc.update(changes)
    for key in ("paper_jperf", "paper_notes"):  # only for the controllers still flown
        doc[key] = {k: v for k, v in doc.get(key, {}).items() if k in doc["controllers"]}
    return doc


def _campaign_file(work: Path, samples: int) -> Path:
    base = _short("engine_fail", 30.0, controllers=["ndi+abc", "snac_ndi+abc"])
    (work / "base.yaml").write_text(yaml.safe_dump(base))
    doc = {"name": "screenshot", "description": "Thrust failure: remaining thrust 0.2-0.9, onset 2-15 s",
           "scenario": "base.yaml", "samples": samples, "seed": 3, "sampling": "latin_hypercube",
           "dispersions": {"failures.0.factor": {"uniform": [0.2, 0.9]}, "failures.0.after_s": {"uniform": [2, 15]},
                           "initial_offset.theta_deg": {"normal": {"mean": 0.0, "sigma": 0.5}}}}
    path = work / "campaign.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def build_campaign(work: Path) -> Path:
    from harness.cli.main import main

    out = work / "campaign_out"
    main(["campaign", str(_campaign_file(work, 24)), "--out", str(out), "--workers", "0"])
    return out / "report.html"


def build_falsify(work: Path) -> Path:
    from harness.cli.main import main

    out = work / "falsify_out"
    main(["falsify", str(_campaign_file(work, 8)), "--budget", "8", "--method", "random", "--shrink-budget", "0",
          "--workers", "0", "--out", str(out)])
    return out / "report.html"


def build_fidelity(work: Path) -> Path:
    from harness.scenario import parse_scenario
    from harness.studies import fidelity as fid
    from harness.studies.doublets import POINTS, doublet_cases

    sc = parse_scenario(_short("velocity_step", 10.0, controllers=["ndi+abc", "snac_ndi+abc"]), "screenshot")
    outcomes = fid.fly_both(sc)
    rows = fid.closed_loop_rows(*outcomes, fid.scenario_tolerances(sc))
    cases = fid.open_loop_cases(sc.jsbsim_aircraft, {"airspeed_fps": (150.0,), "altitude_ft": (3000.0,)})
    doublets = doublet_cases(sc.jsbsim_aircraft, POINTS[:1])
    verdicts = [r["verdict"] for r in rows] + [c["verdict"] for c in cases] + [d["verdict"] for d in doublets]
    out = work / "fidelity_out"
    fid.write_report(out, f"Plant fidelity: {sc.name}", "pass" if all(v == "pass" for v in verdicts) else "fail",
                     sc, outcomes, rows, sc.jsbsim_aircraft, cases, doublets)
    return out / "report.html"


def build_regress(work: Path) -> Path:
    from harness.cli.main import main

    scenario = _short("velocity_step", 8.0, controllers=["ndi", "ndi+abc"])
    (work / "step.yaml").write_text(yaml.safe_dump(scenario))
    (work / "pitch.yaml").write_text(yaml.safe_dump(_short("pitch_doublet", 25.0, controllers=["ndi"])))
    suite = {"name": "screenshot", "plants": ["analytic"], "decimate": 10,
             "tolerances": {"metrics": {"*": {"abs": 1e-6, "rel": 1e-3}},
                            "traces": {"U_fps": {"abs": 0.01}, "theta_deg": {"abs": 0.005}}},
             "scenarios": [{"scenario": "step.yaml"}, {"scenario": "pitch.yaml"}]}
    (work / "suite.yaml").write_text(yaml.safe_dump(suite))
    args = [str(work / "suite.yaml"), "--baseline", str(work / "baseline"), "--out", str(work / "regress_out"),
            "--junit", str(work / "junit.xml")]
    main(["regress", *args, "--update-baseline"])
    changed = copy.deepcopy(scenario)
    changed["gains"] = {**changed.get("gains", {}), "ku": 0.25}  # a changed gain: the step case moves
    (work / "step.yaml").write_text(yaml.safe_dump(changed))
    main(["regress", *args])
    return work / "regress_out" / "report.html"


def build_reproduce(work: Path) -> Path:
    from harness.cli.main import main

    cases = work / "cases"
    cases.mkdir()
    (cases / "engine_fail.yaml").write_text(yaml.safe_dump(_short("engine_fail", 20.0)))
    out = work / "reproduce_out"
    main(["reproduce", "--scenarios", str(cases), "--no-literal", "--out", str(out)])
    return out / "report.html"


BUILDERS: dict[str, Callable[[Path], Path]] = {"campaign": build_campaign, "fidelity": build_fidelity,
                                               "regress": build_regress, "reproduce": build_reproduce,
                                               "falsify": build_falsify}


def screenshot(page: Path, stem: Path, height: int, tile: int) -> list[Path]:
    """Shoot ``page`` at :data:`WIDTH` x ``height`` px and cut it into tiles of ``tile`` px, the blank end
    dropped; the tiles written."""
    from PIL import Image, ImageChops

    shot = stem.with_name(stem.name + "_full.png")
    subprocess.run(["chromium", "--headless", "--no-sandbox", "--hide-scrollbars", f"--screenshot={shot}",
                    f"--window-size={WIDTH},{height}", page.resolve().as_uri()], check=True, capture_output=True,
                   timeout=120)
    im = Image.open(shot).convert("RGB")
    box = ImageChops.difference(im, Image.new("RGB", im.size, "white")).getbbox()
    bottom = min(im.height, (box[3] if box else 0) + 20)
    shot.unlink()
    tiles = []
    for k, top in enumerate(range(0, bottom, tile), 1):
        path = stem.with_name(f"{stem.name}_{k}.png")
        im.crop((0, top, WIDTH, min(bottom, top + tile))).save(path)
        tiles.append(path)
    return tiles


def _out_dir(out: Path) -> Path:
    if out.exists() and any(out.iterdir()) and not (out / MARKER).exists():
        sys.exit(f"{out}: exists and was not written by this script; give another --out")
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("PNG screenshots written by benchmarks/screenshot_reports.py\n")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="runs/report_screenshots", help="directory for the PNGs")
    ap.add_argument("--only", default=",".join(BUILDERS), help=f"comma-separated reports ({', '.join(BUILDERS)})")
    ap.add_argument("--height", type=int, default=12000, help="page height shot, px (longer pages are cut)")
    ap.add_argument("--tile", type=int, default=3000, help="tile height, px")
    args = ap.parse_args()
    if shutil.which("chromium") is None:
        sys.exit("chromium is not on the PATH")
    names = [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = sorted(set(names) - set(BUILDERS))
    if unknown:
        sys.exit(f"--only: unknown report {unknown[0]!r} (known: {', '.join(BUILDERS)})")
    out = _out_dir(Path(args.out))
    with tempfile.TemporaryDirectory(prefix="screenshot_reports_") as tmp:
        for i, name in enumerate(names, 1):
            work = Path(tmp) / name
            work.mkdir()
            print(f"[{i}/{len(names)}] {name}: building from small runs ...", flush=True)
            t0 = time.perf_counter()
            page = BUILDERS[name](work)
            built = time.perf_counter() - t0
            for old in [*out.glob(f"{name}_[0-9]*.png"), *out.glob(f"{name}_open_[0-9]*.png")]:
                old.unlink()  # this script's tiles of an earlier run (the directory is marked as its own)
            tiles = screenshot(page, out / name, args.height, args.tile)
            text = page.read_text(encoding="utf-8")
            if "<details" in text:  # the folded sections, unfolded: what a reader finds on opening them
                opened = page.with_name("report_open.html")
                opened.write_text(text.replace("<details>", "<details open>").replace("<details ", "<details open "),
                                  encoding="utf-8")
                tiles += screenshot(opened, out / f"{name}_open", args.height, args.tile)
            print(f"    built in {built:.0f} s; {len(tiles)} PNGs: {', '.join(str(t) for t in tiles)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

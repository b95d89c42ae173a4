"""``harness fit-model``: the command line of model identification (:mod:`aircraft_models.jsbsim.identify`).

It writes the identified aircraft data file (``MODEL.yaml``, named after the JSBSim model) to the
user data directory or ``--out``, and never replaces a file it did not write.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from aircraft_models.aircraft import DATA_DIR, DATA_ENV, load_aircraft, user_data_dir

__all__ = ["fit_output"]


def fit_output(out: str | None, model: str) -> Path:
    """The file ``fit-model`` writes for JSBSim ``model``: named after the model, checked before the
    (slow) identification. It replaces only a file this command wrote."""
    from aircraft_models.jsbsim.identify import FIT_MARK
    from aircraft_models.jsbsim.settings import available_jsbsim_models
    from harness.errors import UserError

    if model not in available_jsbsim_models():
        raise UserError(f"unknown JSBSim aircraft {model!r}; supported: {', '.join(available_jsbsim_models())}")
    if out is None:
        path = user_data_dir() / f"{model}.yaml"
    else:
        p = Path(out)
        # a trailing slash names a folder, also one that does not exist yet (Path() drops the slash)
        folder = p.is_dir() or out.endswith(("/", os.sep))
        path = p / f"{model}.yaml" if folder else p
    if path.suffix not in (".yaml", ".yml") or path.stem != model:
        raise UserError(f"{path}: the file must be named after the model it holds: {model}.yaml")
    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise UserError(f"{path}: exists and is not a regular file; fit-model will not replace it")
    if path.exists():
        try:
            head = path.read_text(encoding="utf-8", errors="replace")[:400]
        except OSError as exc:
            raise UserError(f"{path}: cannot read the existing file: {exc.strerror or exc}") from None
        if FIT_MARK not in head.split("\n", 1)[0]:
            raise UserError(f"{path}: exists and was not written by harness fit-model; it will not be replaced "
                            "(choose another --out)")
    return path


def cmd_fit(args: argparse.Namespace) -> int:
    """``harness fit-model``: identify the model from JSBSim and write its YAML; returns the exit code."""
    from aircraft_models.jsbsim.identify import identify, render_yaml, trim_comparison
    from aircraft_models.jsbsim.settings import load_jsbsim_data
    from harness.report.output import write_atomic

    out = fit_output(args.out, args.jsbsim_model)  # before the identification: a refusal costs nothing
    from harness.progress import progress_bar

    s = load_jsbsim_data(args.jsbsim_model).identification
    with progress_bar(len(s.grid_airspeeds_fps) * len(s.grid_altitudes_ft), f"identifying {args.jsbsim_model}") as bar:
        result = identify(args.jsbsim_model, args.airspeed, args.altitude, progress=bar.update)
    write_atomic(out, render_yaml(result).encode())
    check = load_aircraft(out)  # what was written is what the analytic plant will read
    d = result.diagnostics
    print(f"fitted {check.name} from JSBSim {args.jsbsim_model} over {len(d['grid'])} trims, anchored at "
          f"{args.airspeed:g} ft/s, {args.altitude:g} ft ({d['samples']} samples; rms residual CL {d['rms_CL']:.1e}, "
          f"Cm {d['rms_Cm']:.1e}, CD along the trim lines {d['rms_CD_trim_line']:.1e})")
    for k, v in check.aero.model_dump().items():
        print(f"  {k:<12} {v:>10.5g}")
    print(f"trim, analytic model vs JSBSim, {args.altitude:g} ft:")
    print(f"  {'V ft/s':>7} {'alpha deg':>19} {'elevator deg':>19} {'thrust lbf':>19} {'thrust err':>10}")
    speeds = sorted({140.0, 170.0, 200.0, float(args.airspeed)})
    for r in trim_comparison(check, speeds, args.altitude):
        print(f"  {r['airspeed_fps']:7.1f} {r['alpha_model']:9.4f} {r['alpha_jsbsim']:9.4f} "
              f"{r['elevator_model']:9.4f} {r['elevator_jsbsim']:9.4f} "
              f"{r['thrust_model']:9.2f} {r['thrust_jsbsim']:9.2f} "
              f"{(r['thrust_model'] / r['thrust_jsbsim'] - 1) * 100:9.2f}%")
    by_name = out.parent.resolve() == user_data_dir().resolve()
    ref = out.stem if by_name else str(out)
    print(f"written: {out} (use it as --aircraft {ref} or `aircraft: {ref}` in a scenario)")
    return 0


def register_cli(subparsers) -> None:
    """Add the ``fit-model`` subcommand to the command line's subparsers."""
    p = subparsers.add_parser("fit-model", help="identify the analytic model of a JSBSim aircraft from the FDM")
    p.add_argument("--jsbsim-model", default="c172p", help="JSBSim aircraft (c172p or c182)")
    p.add_argument("--airspeed", type=float, default=168.9, help="true airspeed of the trim, ft/s")
    p.add_argument("--altitude", type=float, default=1000.0, help="altitude of the trim, ft")
    p.add_argument("--out", help="aircraft data file (named after the model, MODEL.yaml) or a directory to write it "
                                 "into (an existing one, or one ending in /; default: the user data directory, "
                                 f"${DATA_ENV} or ~/.local/share/snac-ndi-harness/aircraft; the shipped "
                                 f"{DATA_DIR.name}/c172p.yaml is rewritten only when named explicitly)")
    p.set_defaults(func=cmd_fit)

"""Loading and trimming a silent JSBSim FDM."""
from __future__ import annotations

from pathlib import Path

from ..plant import PlantError
from ..trim import TrimError
from .log import LOG, jsbsim, silence
from .properties import PROPERTIES

__all__ = ["ROOT_DIR", "load_fdm", "trim_fdm"]

ROOT_DIR = Path(jsbsim.get_default_root_dir())


def load_fdm(model: str, aircraft_dir: Path, dt_s: float, properties: dict[str, str] | None = None
             ) -> "jsbsim.FGFDMExec":
    """A silent FDM of ``aircraft_dir/<model>/<model>.xml`` (installed engines and systems), at step
    ``dt_s``; raises :class:`PlantError` if it does not load or lacks one of ``properties``
    (default :data:`PROPERTIES`)."""
    silence()
    seen = LOG.count
    fdm = jsbsim.FGFDMExec(None)
    fdm.disable_output()
    ok = fdm.load_model_with_paths(model, str(aircraft_dir), str(ROOT_DIR / "engine"), str(ROOT_DIR / "systems"),
                                   True)
    if not ok:
        raise PlantError(f"JSBSim could not load aircraft {model!r}: {LOG.since(seen) or 'no reason given'}")
    catalog = {entry.split(" ")[0] for entry in fdm.get_property_catalog()}
    missing = [p for p in (properties or PROPERTIES).values() if p not in catalog]
    if missing:
        raise PlantError(f"JSBSim aircraft {model!r} lacks propert{'y' if len(missing) == 1 else 'ies'} "
                         f"{', '.join(missing)}")
    fdm.set_dt(dt_s)
    return fdm


def trim_fdm(fdm: "jsbsim.FGFDMExec", airspeed_fps: float, altitude_ft: float, model: str = "") -> None:
    """JSBSim's full trim, level flight at a true airspeed, engine running; raises :class:`TrimError`
    with JSBSim's own reason."""
    p = PROPERTIES
    fdm[p["ic_h"]] = altitude_ft
    fdm[p["ic_vt"]] = airspeed_fps
    fdm[p["ic_gamma"]] = 0.0
    fdm.run_ic()
    fdm[p["engine_running"]] = -1
    seen = LOG.count
    try:
        fdm[p["do_trim"]] = 1  # full trim: longitudinal trim alone lets the c172p roll off
    except jsbsim.BaseError as exc:
        log = LOG.since(seen)
        raise TrimError(f"JSBSim trim of {model or 'the aircraft'} at {airspeed_fps:g} ft/s, {altitude_ft:g} ft: "
                        f"JSBSim found no trim ({exc}{': ' + log if log else ''})") from None

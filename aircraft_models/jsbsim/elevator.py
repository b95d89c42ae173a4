"""The definition's pitch channel, read from the FCS XML: elevator rad <-> normalised command."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from ..jit import kernel
from ..plant import PlantError
from .properties import PROPERTIES

__all__ = ["ElevatorChain", "faulty_elevator_kernel", "norm_kernel"]


@kernel
def norm_kernel(rad_min, rad_max, elevator_rad):
    """The summed normalised command of the pitch chain giving this surface deflection, clipped to the
    travel ``rad_min`` (negative, trailing edge up) .. ``rad_max`` (:class:`ElevatorChain`)."""
    if elevator_rad >= 0.0:
        return min(elevator_rad / rad_max, 1.0)
    return max(elevator_rad / -rad_min, -1.0)


@kernel
def faulty_elevator_kernel(de, de_prev, stuck, stuck_at, rate_limit, offset, dt):
    """The surface command under the elevator faults (rad): held at ``stuck_at`` when stuck, else moved
    from ``de_prev`` by at most ``rate_limit`` dt (inf: no extra limit); then the offset added.
    Returns (surface command, the new de_prev: the command before the offset)."""
    if stuck:
        de = stuck_at
    elif rate_limit < math.inf:
        step = rate_limit * dt
        de = min(max(de, de_prev - step), de_prev + step)
    return de + offset, de


@dataclass(frozen=True)
class ElevatorChain:
    """The definition's pitch channel: ``rad = gain * deg_per_unit * clip(cmd + trim, -1, 1)``,
    with ``deg_per_unit`` = ``deg_max`` above zero and ``-deg_min`` below (a zero-centred
    ``aerosurface_scale``)."""

    gain: float  # rad per deg (c172p: 0.01745)
    deg_min: float  # surface range at norm -1 (c172p: -28, trailing edge up)
    deg_max: float  # surface range at norm +1 (c172p: +23, trailing edge down)

    @cached_property
    def rad_min(self) -> float:
        """The surface's lower stop, rad."""
        return self.gain * self.deg_min

    @cached_property
    def rad_max(self) -> float:
        """The surface's upper stop, rad."""
        return self.gain * self.deg_max

    def norm(self, elevator_rad: float) -> float:
        """The summed normalised command giving this surface deflection (clipped to the travel)."""
        return norm_kernel(self.rad_min, self.rad_max, float(elevator_rad))

    @classmethod
    def from_definition(cls, xml_path: Path, model: str) -> "ElevatorChain":
        """Read the chain from the aircraft XML, checking it has the expected form."""
        root = ET.parse(xml_path).getroot()
        comps = {(c.findtext("output") or "").strip() or f"fcs/{_prop_name(c.get('name', ''))}": c
                 for c in root.iter() if c.tag in ("summer", "aerosurface_scale")}
        surface = comps.get(PROPERTIES["elevator_pos"])
        where = f"JSBSim aircraft {model!r}"
        if surface is None or surface.tag != "aerosurface_scale":
            raise PlantError(f"{where}: no aerosurface_scale writing {PROPERTIES['elevator_pos']}")
        summer = comps.get((surface.findtext("input") or "").strip())
        inputs = {(i.text or "").strip() for i in summer.findall("input")} if summer is not None else set()
        if summer is None or summer.tag != "summer" or inputs != {PROPERTIES["elevator_cmd"], PROPERTIES["pitch_trim"]}:
            raise PlantError(f"{where}: elevator surface is not fed by a summer of "
                             f"{PROPERTIES['elevator_cmd']} and {PROPERTIES['pitch_trim']}")
        if surface.find("domain") is not None or surface.get("zero_centered", "true").lower() != "true":
            raise PlantError(f"{where}: elevator aerosurface_scale has an unsupported domain")
        return cls(float(surface.findtext("gain", "1")), float(surface.findtext("range/min")),
                   float(surface.findtext("range/max")))


def _prop_name(component_name: str) -> str:
    """JSBSim's default output property of an FCS component: lower case, spaces to dashes."""
    return component_name.strip().lower().replace(" ", "-")



"""A failure-ready copy of a JSBSim aircraft definition, written into a sandbox.

JSBSim recomputes its ``aero/coefficient/*`` properties every step, so writing
them does nothing, and it has no thrust-scale property. The failures are
therefore built into a generated copy of the aircraft XML, never the installed
file, with three extra properties (1 = healthy) the plant sets at run time:

- ``failures/thrust-scale``: an external force at the propeller, along the
  thrust line, of magnitude ``(1 - scale) * thrust``; the net thrust (force and
  its moment) is ``scale * thrust``. The propeller itself (rpm, prop wash on the
  tail) is untouched.
- ``failures/elevator-scale``: multiplies every aerodynamic function that reads
  the elevator position (lift, drag and pitching moment due to elevator).
- ``failures/cm-alpha-scale``: scales the aircraft's whole static Cm_alpha about
  the centre of gravity. It multiplies the pitching-moment function(s) linear in
  ``aero/alpha-rad`` (c172p: ``aero/coefficient/Cmalpha``, -1.8/rad), and an added
  function ``aero/coefficient/Cmalpha-arm-failure`` contributes
  ``(scale - 1) * failures/cm-alpha-arm-per-rad * alpha``: the part of Cm_alpha
  that comes from the lift acting behind/above the cg (c172p: -0.136/rad), which
  the plant measures and writes (:meth:`JSBSimPlant.cm_alpha_arm`).
- ``failures/cm-q-scale``: multiplies the pitching-moment function(s) that read
  the pitch rate ``velocities/q-aero-rad_sec`` (c172p: ``aero/coefficient/Cmq``).
- ``failures/cl-alpha-scale``: an added lift function
  ``(scale - 1) * (F(alpha) - F(0))`` for each lift function ``F`` tabulated in
  ``aero/alpha-rad`` (c172p: ``aero/coefficient/CLwbh``): the lift's variation with
  alpha scales, its value at zero alpha stays (as CL0 + factor * CL_alpha * alpha).
- mass and pitch inertia: four added point masses of zero weight
  (:data:`FAILURE_POINTMASSES`) at the empty cg, which the plant weighs and moves
  at run time: one at the cg changes the mass; two at the cg -/+ a lever along x and
  one of minus twice their weight at the cg change Iyy (and Izz) but not the mass or cg.

A switch for model identification, ``ident/alphadot-scale`` (1 in flight),
multiplies the alpha-dot terms so that static samples can turn them off.
All extra factors are exactly 1 (or add exactly 0) when healthy: the copy trims
and flies bit-for-bit like the installed definition.

Every edit is checked: a definition that lacks what an edit needs raises
:class:`~aircraft_models.plant.PlantError` naming it.
"""
from __future__ import annotations

import copy
import math
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

from ..plant import PlantError

__all__ = ["ALPHADOT_INPUT", "ALPHADOT_SWITCH", "ALPHA_INPUT", "ALPHA_ZERO", "CL_ALPHA_FUNCTION", "CM_ALPHA_ARM",
           "CM_ALPHA_ARM_FUNCTION", "ELEVATOR_INPUTS", "FAILURE_POINTMASSES", "FAILURE_PROPERTIES", "PITCH_RATE_INPUT",
           "THRUST_LOSS_FORCE", "failure_copy", "pointmass_index"]

#: :class:`~aircraft_models.failures.PlantFaults` field -> the property of the generated copy carrying it
FAILURE_PROPERTIES: dict[str, str] = {
    "thrust_scale": "failures/thrust-scale",
    "elevator_scale": "failures/elevator-scale",
    "cm_alpha_scale": "failures/cm-alpha-scale",
    "cm_q_scale": "failures/cm-q-scale",
    "cl_alpha_scale": "failures/cl-alpha-scale",
}
ALPHA_ZERO = "failures/alpha-zero"  # 0: the lift table at zero alpha
CL_ALPHA_FUNCTION = "aero/coefficient/CLalpha-failure"
#: point masses added to the copy, in this order after the definition's own
FAILURE_POINTMASSES = ("failure-mass", "failure-iyy-fore", "failure-iyy-aft", "failure-iyy-centre")
CM_ALPHA_ARM = "failures/cm-alpha-arm-per-rad"  # the cg-arm part of Cm_alpha, written by the plant
CM_ALPHA_ARM_FUNCTION = "aero/coefficient/Cmalpha-arm-failure"
THRUST_LOSS_FORCE = "thrust-loss"  # external_reactions/<name>/... in the copy
ELEVATOR_INPUTS = ("fcs/elevator-pos-rad", "fcs/mag-elevator-pos-rad")
ALPHA_INPUT = "aero/alpha-rad"
PITCH_RATE_INPUT = "velocities/q-aero-rad_sec"
#: multiplies the alpha-dot terms (1 in flight), so identification can switch them off
ALPHADOT_SWITCH = "ident/alphadot-scale"
ALPHADOT_INPUT = "aero/alphadot-rad_sec"


def _reads(func: ET.Element, names: tuple[str, ...]) -> bool:
    """True if the function's top-level operation takes one of ``names`` as a direct factor."""
    ops = [c for c in func if c.tag != "description"]
    return len(ops) == 1 and ops[0].tag == "product" and any(
        p.tag == "property" and (p.text or "").strip() in names for p in ops[0])


def _scale_function(func: ET.Element, prop: str) -> None:
    """Wrap the function's body in a product with ``prop``, so it is multiplied by it."""
    body = [c for c in func if c.tag != "description"]
    for c in body:
        func.remove(c)
    product = ET.SubElement(func, "product")
    ET.SubElement(product, "property").text = prop
    product.extend(body)


def _thruster(root: ET.Element, where: str) -> ET.Element:
    engines = root.findall("propulsion/engine")
    if len(engines) != 1 or engines[0].find("thruster") is None:
        raise PlantError(f"{where}: the thrust failure needs exactly one engine with a thruster, "
                         f"found {len(engines)} engines")
    return engines[0].find("thruster")


def _add_thrust_loss(root: ET.Element, where: str) -> None:
    thruster = _thruster(root, where)
    loc = thruster.find("location")
    if loc is None:
        raise PlantError(f"{where}: thruster has no <location>")
    orient = thruster.find("orient")
    pitch = yaw = 0.0
    if orient is not None:
        to_rad = math.radians if orient.get("unit", "RAD").upper() == "DEG" else float
        pitch = to_rad(float(orient.findtext("pitch", "0")))
        yaw = to_rad(float(orient.findtext("yaw", "0")))
    ext = root.find("external_reactions")
    if ext is None:
        ext = ET.Element("external_reactions")
        root.insert(list(root).index(root.find("aerodynamics")) + 1, ext)
    force = ET.SubElement(ext, "force", name=THRUST_LOSS_FORCE, frame="BODY")
    func = ET.SubElement(force, "function")
    prod = ET.SubElement(func, "product")
    ET.SubElement(prod, "property").text = "propulsion/engine/thrust-lbs"
    diff = ET.SubElement(prod, "difference")
    ET.SubElement(diff, "value").text = "1.0"
    ET.SubElement(diff, "property").text = FAILURE_PROPERTIES["thrust_scale"]
    force.append(copy.deepcopy(loc))  # same point as the thrust: the loss removes its moment too
    direction = ET.SubElement(force, "direction")  # opposite to the thrust line, body axes
    for axis, v in zip("xyz", (-math.cos(pitch) * math.cos(yaw), -math.cos(pitch) * math.sin(yaw), math.sin(pitch))):
        ET.SubElement(direction, axis).text = repr(v)


def _add_cm_alpha_arm(pitch: ET.Element) -> None:
    """(scale - 1) * arm * alpha * qbar S cbar: scales the cg-arm part of Cm_alpha with the rest."""
    func = ET.SubElement(pitch, "function", name=CM_ALPHA_ARM_FUNCTION)
    ET.SubElement(func, "description").text = "cm_alpha_true failure: the cg-arm part of Cm_alpha"
    prod = ET.SubElement(func, "product")
    for prop in ("aero/qbar-psf", "metrics/Sw-sqft", "metrics/cbarw-ft", ALPHA_INPUT, CM_ALPHA_ARM):
        ET.SubElement(prod, "property").text = prop
    diff = ET.SubElement(prod, "difference")
    ET.SubElement(diff, "property").text = FAILURE_PROPERTIES["cm_alpha_scale"]
    ET.SubElement(diff, "value").text = "1.0"


def _alpha_table(func: ET.Element) -> ET.Element | None:
    """The table of a lift function ``product(..., table(aero/alpha-rad, ...))``, if it is one."""
    ops = [c for c in func if c.tag != "description"]
    if len(ops) != 1 or ops[0].tag != "product":
        return None
    tables = [c for c in ops[0] if c.tag == "table"]
    if len(tables) != 1:
        return None
    if not any((v.text or "").strip() == ALPHA_INPUT for v in tables[0].findall("independentVar")):
        return None
    return tables[0]


def _add_cl_alpha(lift: ET.Element, funcs: list[ET.Element]) -> None:
    """(scale - 1) * (F(alpha) - F(0)) for each lift function F tabulated in alpha."""
    for i, f in enumerate(funcs):
        new = ET.SubElement(lift, "function", name=CL_ALPHA_FUNCTION + ("" if i == 0 else f"-{i}"))
        ET.SubElement(new, "description").text = "cl_alpha_true failure: scales the lift's variation with alpha"
        prod = ET.SubElement(new, "product")
        (body,) = [c for c in f if c.tag != "description"]
        table = _alpha_table(f)
        for c in body:
            if c is not table:
                prod.append(copy.deepcopy(c))
        scale = ET.SubElement(prod, "difference")
        ET.SubElement(scale, "property").text = FAILURE_PROPERTIES["cl_alpha_scale"]
        ET.SubElement(scale, "value").text = "1.0"
        diff = ET.SubElement(prod, "difference")
        diff.append(copy.deepcopy(table))
        at_zero = copy.deepcopy(table)
        for v in at_zero.findall("independentVar"):
            if (v.text or "").strip() == ALPHA_INPUT:
                v.text = ALPHA_ZERO
        diff.append(at_zero)


def _add_pointmasses(root: ET.Element, where: str) -> None:
    mb = root.find("mass_balance")
    cg = mb.find("location") if mb is not None else None
    if cg is None:
        raise PlantError(f"{where}: no <mass_balance> with a cg <location>")
    for name in FAILURE_POINTMASSES:
        pm = ET.SubElement(mb, "pointmass", name=name)
        ET.SubElement(pm, "weight", unit="LBS").text = "0"
        loc = copy.deepcopy(cg)
        loc.attrib.pop("name", None)
        pm.append(loc)


def pointmass_index(root_dir: Path, model: str) -> int:
    """Index of the first of :data:`FAILURE_POINTMASSES` among the copy's point masses."""
    root = ET.parse(root_dir / model / f"{model}.xml").getroot()
    names = [pm.get("name") for pm in root.iter("pointmass")]
    return names.index(FAILURE_POINTMASSES[0])


def failure_copy(root_dir: Path, model: str, sandbox: Path) -> Path:
    """Write ``sandbox/aircraft/<model>/<model>.xml`` with the failure properties; return ``sandbox/aircraft``.

    Other files of the aircraft's folder are copied unchanged; ``<output>``
    directives are dropped so the copy writes no files and opens no sockets.
    """
    src = root_dir / "aircraft" / model
    where = f"JSBSim aircraft {model!r}"
    dst = sandbox / "aircraft" / model
    shutil.copytree(src, dst)
    path = dst / f"{model}.xml"
    try:
        tree = ET.parse(path)
    except ET.ParseError as exc:
        raise PlantError(f"{where}: cannot parse {path.name}: {exc}") from None
    root = tree.getroot()
    for out in root.findall("output"):
        root.remove(out)
    aero = root.find("aerodynamics")
    if aero is None:
        raise PlantError(f"{where}: no <aerodynamics> section")
    declared = {**{p: "1.0" for p in FAILURE_PROPERTIES.values()}, CM_ALPHA_ARM: "0.0", ALPHADOT_SWITCH: "1.0",
                ALPHA_ZERO: "0.0"}
    for i, (prop, value) in enumerate(declared.items()):  # declared, so they exist from load
        decl = ET.Element("property", value=value)
        decl.text = prop
        aero.insert(i, decl)

    pitch = next((a for a in aero.findall("axis") if a.get("name", "").upper() == "PITCH"), None)
    elevator = [f for f in aero.iter("function") if _reads(f, ELEVATOR_INPUTS)]
    cm_alpha = [f for f in (pitch.findall("function") if pitch is not None else []) if _reads(f, (ALPHA_INPUT,))]
    alphadot = [f for f in aero.iter("function") if _reads(f, (ALPHADOT_INPUT,))]
    cm_q = [f for f in (pitch.findall("function") if pitch is not None else []) if _reads(f, (PITCH_RATE_INPUT,))]
    for found, what in ((elevator, "reads the elevator position"), (cm_alpha, f"is a pitching moment linear in "
                        f"{ALPHA_INPUT}"), (alphadot, f"reads {ALPHADOT_INPUT}"),
                        (cm_q, f"is a pitching moment linear in {PITCH_RATE_INPUT}")):
        if not found:
            raise PlantError(f"{where}: no aerodynamic function {what}")
    for funcs, prop in ((elevator, FAILURE_PROPERTIES["elevator_scale"]),
                        (cm_alpha, FAILURE_PROPERTIES["cm_alpha_scale"]), (alphadot, ALPHADOT_SWITCH),
                        (cm_q, FAILURE_PROPERTIES["cm_q_scale"])):
        for f in funcs:
            _scale_function(f, prop)
    lift = next((a for a in aero.findall("axis") if a.get("name", "").upper() == "LIFT"), None)
    cl_alpha = [f for f in (lift.findall("function") if lift is not None else []) if _alpha_table(f) is not None]
    if not cl_alpha:
        raise PlantError(f"{where}: no lift function tabulated in {ALPHA_INPUT}")
    _add_cm_alpha_arm(pitch)
    _add_cl_alpha(lift, cl_alpha)
    _add_thrust_loss(root, where)
    _add_pointmasses(root, where)
    tree.write(path, encoding="unicode", xml_declaration=True)
    return sandbox / "aircraft"

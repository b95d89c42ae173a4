"""Defaults only in the scenario schema (controllers/base.py): no constructor or factory of a controller
repeats, let alone contradicts, the schema's default for a setting it takes."""
from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
from collections.abc import Callable

import pytest

import controllers
from aircraft_models.aircraft import load_aircraft
from controllers import registry
from controllers.base import ControllerSettings
from harness.run import controller_settings

from .conftest import scenario_for

#: the settings the schema gives a controller (every ControllerSettings field but the aircraft)
SETTINGS = tuple(f.name for f in dataclasses.fields(ControllerSettings) if f.name != "aircraft")


@pytest.fixture(scope="module")
def schema_defaults() -> dict[str, object]:
    """Each setting's value in a scenario that sets none: the schema's defaults, through the one path."""
    sc = scenario_for("ndi", "cessna182")
    settings = controller_settings(sc, load_aircraft(sc.aircraft))
    return {name: getattr(settings, name) for name in SETTINGS}


def _callables() -> dict[str, Callable]:
    """Every class (its constructor) and function defined in the controllers package, the registry's
    factories included (by name: ``module.Class`` or ``module.function``)."""
    out: dict[str, Callable] = {}
    for info in pkgutil.walk_packages(controllers.__path__, "controllers."):
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            obj = getattr(obj, "py_func", obj)  # a compiled kernel: its Python function
            if getattr(obj, "__module__", None) == info.name and (inspect.isclass(obj) or inspect.isfunction(obj)):
                out[f"{info.name}.{name}"] = obj
    for name, entry in registry.CONTROLLERS.items():
        out[f"registry.CONTROLLERS[{name!r}]"] = entry.load()
    return out


def _parameters(fn: Callable) -> dict[str, inspect.Parameter]:
    """``fn``'s parameters (a class: its constructor's); {} for one without a Python signature."""
    try:
        return dict(inspect.signature(fn).parameters)
    except (TypeError, ValueError):  # e.g. an exception class with the builtin constructor
        return {}


def _defaults(fn: Callable) -> dict[str, object]:
    """The defaults of ``fn``'s parameters (a dataclass: of its fields)."""
    if inspect.isclass(fn) and dataclasses.is_dataclass(fn):
        return {f.name: f.default for f in dataclasses.fields(fn) if f.default is not dataclasses.MISSING}
    return {n: p.default for n, p in _parameters(fn).items() if p.default is not inspect.Parameter.empty}


def repeated_defaults(fns: dict[str, Callable], schema: dict[str, object]) -> list[str]:
    """``where: name=default contradicts|repeats the schema's value`` for every default of a schema
    setting outside the schema (a repeated one is the next contradiction when the schema changes)."""
    return [f"{where}: {name}={value!r} {'repeats' if value == schema[name] else 'contradicts'} the schema's "
            f"{schema[name]!r}"
            for where, fn in fns.items() for name, value in _defaults(fn).items() if name in schema]


def test_the_walk_sees_the_controllers_and_their_settings():
    """The names the test matches on are the ones the constructors use: each setting is a parameter of
    some constructor or factory it walks (else the check below could not fail)."""
    fns = _callables()
    for must in ("controllers.bias_corrector.AchievedControlsCorrector",
                 "controllers.bias_corrector.DesiredAccelerationCorrector", "controllers.ndi.NDIController",
                 "controllers.snac_ndi.SNACNDIController", "controllers.base.ControllerSettings",
                 "registry.CONTROLLERS['ndi']", "registry.CONTROLLERS['snac_ndi']"):
        assert must in fns
    params = {n for fn in fns.values() if not dataclasses.is_dataclass(fn) for n in _parameters(fn)}
    assert set(SETTINGS) <= params


def test_no_constructor_repeats_a_schema_default(schema_defaults):
    assert repeated_defaults(_callables(), schema_defaults) == []


def test_a_contradicting_default_is_caught(schema_defaults):
    class Corrector:
        def __init__(self, sigma: float, max_weight_pitch: float = 200.0) -> None: ...

    assert schema_defaults["max_weight_pitch"] == 600.0
    assert repeated_defaults({"Corrector": Corrector}, schema_defaults) == [
        "Corrector: max_weight_pitch=200.0 contradicts the schema's 600.0"]

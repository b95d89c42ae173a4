"""The stage between plant and controller: failures, sensors and atmosphere of one run.

Declared once in the scenario (``failures``, ``sensors``, ``atmosphere``, ``seed``) and
built per run by :func:`harness.run.run_scenario`; the simulation loop only calls
:meth:`Layer.start`, :meth:`Layer.update` (at the steps :meth:`Layer.next_failure_step` names),
:meth:`Layer.sense` and :meth:`Layer.record`, and a compiled loop :meth:`Layer.sensor_tables`,
so a new failure kind, sensor effect or disturbance never touches the loop.

Random streams: ``SeedSequence(seed, spawn_key=(0,))`` for the atmosphere,
``(1, i)`` for sensor entry ``i``: fixed by the scenario and its seed, the same for
every controller of the scenario.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from aircraft_models.affine import AffineModel
from aircraft_models.aircraft import AircraftData
from aircraft_models.failures import FailureSchedule
from aircraft_models.plant import Plant
from aircraft_models.states import Observation
from aircraft_models.wind import AtmosphereSpec
from controllers.base import Controller
from harness.loop.sensors import SensorSpec, SensorStage, SensorTables, air_data

__all__ = ["Layer"]


class Layer:
    """Failures, sensors and atmosphere of one run (see the module docstring).

    ``model_for(aircraft)`` builds the controllers' model from erroneous aircraft data.
    """

    def __init__(self, failures: Sequence = (), sensors: Sequence[SensorSpec] = (),
                 atmosphere: AtmosphereSpec | None = None, seed: int = 0, *,
                 aircraft: AircraftData | None = None, model_for: Callable[[AircraftData], AffineModel] | None = None,
                 airspeed_fps: float = 0.0, altitude_ft: float = 0.0) -> None:
        self.failures, self.sensor_specs = list(failures), list(sensors)
        self.atmosphere = atmosphere if atmosphere is not None and atmosphere.active else None
        self.seed = int(seed)
        self.aircraft, self.model_for = aircraft, model_for
        self.airspeed_fps, self.altitude_ft = airspeed_fps, altitude_ft
        self._tables: tuple[tuple[float, int], SensorTables] | None = None  # sensor_tables's, by (dt_s, n)
        if any(f.on_model for f in self.failures) and (aircraft is None or model_for is None):
            raise ValueError("model-error failures need the controllers' aircraft data and model_for")

    def __bool__(self) -> bool:
        return bool(self.failures or self.sensor_specs or self.atmosphere)

    def start(self, plant: Plant, dt_s: float) -> None:
        """After the plant's reset: fresh schedules and generators for this run."""
        self._schedule = FailureSchedule(self.failures, self.aircraft) if self.failures else None
        # a run after a compiled one: the first draws from its tables (no generators unless the Python loop flies)
        first = self._tables[1].draws[:, :, 0] if self._tables is not None else None
        self._sensors = SensorStage(self.sensor_specs, dt_s, self.seed, first)
        self._plant = plant
        if self.atmosphere is not None:
            plant.set_atmosphere(self.atmosphere, self.airspeed_fps, self.altitude_ft, dt_s,
                                 np.random.SeedSequence(self.seed, spawn_key=(0,)))

    def update(self, t: float, plant: Plant, controller: Controller) -> None:
        """Failures due at ``t``: the plant's fault state and the controllers' model."""
        if self._schedule is None:
            return
        faults, aircraft = self._schedule.update(t)
        if aircraft is not None:
            controller.set_model(self.model_for(aircraft))  # type: ignore[misc]
        if faults is not None:
            plant.set_faults(faults)

    def next_failure_step(self, t: np.ndarray, k: int) -> int:
        """The first step from ``k`` on at which :meth:`update` may change something (after :meth:`start`).

        Parameters
        ----------
        t : the run's step times, s
        k : the first step to consider

        Returns
        -------
        that step, or ``len(t)`` when no failure changes anything in the rest of the run
        """
        return self._schedule.next_due_step(t, k) if self._schedule is not None else len(t)

    def sensor_tables(self, dt_s: float, n: int) -> SensorTables:
        """The run's sensors, with the draws of a fresh stage, for a compiled loop of ``n`` steps: those of the
        stage :meth:`start` built when it has sensed only the start (its generators are then the loop's), and
        the same tables again for every run of this layer at ``dt_s`` and ``n`` (the controllers of a scenario:
        the same specs and seed give the same draws; the loops only read them).

        Parameters
        ----------
        dt_s : the control step, s
        n : the run's number of steps

        Returns
        -------
        the :class:`~harness.loop.sensors.SensorTables` (empty without sensors)
        """
        key = (dt_s, n)
        if self._tables is None or self._tables[0] != key:
            stage = getattr(self, "_sensors", None)
            if stage is None or stage.dt_s != dt_s or stage.calls > 1 or stage.spent:
                stage = SensorStage(self.sensor_specs, dt_s, self.seed)
            self._tables = (key, stage.tables(n))
        return self._tables[1]

    def sense(self, t: float, obs: Observation) -> Observation:
        """What the controller gets: U, W air-relative in wind (air data), then the sensor errors."""
        if self.atmosphere is not None:
            obs = air_data(obs, self._plant.wind_body())
        return self._sensors.sense(t, obs) if self._sensors else obs

    def record(self, plant: Plant) -> dict[str, float]:
        """Channels to log this step: what the controller saw, and the wind."""
        out = self._sensors.record() if self._sensors else {}
        if self.atmosphere is not None:
            u, w = plant.wind_body()
            out["wind_u_fps"], out["wind_w_fps"] = u, w
        return out

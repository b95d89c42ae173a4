"""Physical constants and unit conversions, each defined once (US customary units, as the paper).

Degrees and radians convert through :func:`math.radians` and :func:`math.degrees` everywhere,
compiled kernels included (numba multiplies by the same ``pi / 180`` and ``180 / pi``).

The ISA sea-level density and the troposphere's lapse constants live in
:mod:`aircraft_models.atmosphere`, their one home: that file's code is part of the SNAC
critics' model fingerprint (``controllers.snac.FINGERPRINT_SOURCES``), so moving them would
make the shipped critics stale. An aircraft data file's own ``mass.g_fps2`` is data, not this
constant (the c172p model's is JSBSim's effective gravity).
"""
from __future__ import annotations

__all__ = ["G_FPS2", "KT_TO_FPS"]

#: standard gravity, ft/s^2 (9.80665 m/s^2 over 0.3048 m/ft, to the precision the paper uses)
G_FPS2 = 32.174
#: one knot in ft/s (1852 m per 3600 s over 0.3048 m/ft)
KT_TO_FPS = 1.6878099

"""International Standard Atmosphere, troposphere, in slug/ft^3."""
from __future__ import annotations

RHO_SL_SLUGFT3 = 0.0023769
_LAPSE_PER_FT = 6.87559e-6
_EXPONENT = 4.2559


def isa_density(altitude_ft: float) -> float:
    """ISA air density at a geopotential altitude below 36,089 ft."""
    if not -2000.0 <= altitude_ft <= 36089.0:
        raise ValueError(f"altitude {altitude_ft} ft is outside the ISA troposphere model")
    return RHO_SL_SLUGFT3 * (1.0 - _LAPSE_PER_FT * altitude_ft) ** _EXPONENT

"""How the package writes a number in its tables, reports and messages (one formatter)."""

import math


def number(value, spec: str = ".4g", missing: str = "-") -> str:
    """``value`` formatted by ``spec`` (``.1f``, ``.4g``, ...); ``missing`` where it is None,
    not a number or not finite; never "-0" (a rounded -0.0 is written as 0)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return missing
    if not math.isfinite(value):
        return missing
    if spec.endswith("f"):  # rounded first, so that -0.04 at one decimal reads 0.0
        value = round(value, int(spec[1:-1] or 6))
    return format(value + 0.0, spec)


def decimals_for(sd) -> int:
    """Decimals that show a posterior sd to two significant figures (and its mean and
    interval to the same place)."""
    if isinstance(sd, bool) or not isinstance(sd, (int, float)) or not math.isfinite(sd):
        return 4
    return max(0, 1 - math.floor(math.log10(sd))) if sd > 0 else 4

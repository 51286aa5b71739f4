"""Physics layer: pure jax.numpy functions of SI arrays (no NumPyro)."""

from .depth import crater_depth, energy_conversion
from .diameter import (
    A_LAAN,
    log_crater_diameter_power_e,
    log_crater_diameter_quarter,
    log_crater_diameter_sh,
    log_crater_diameter_sh_derived,
    log_crater_diameter_sh_free,
    log_crater_diameter_spreading,
    log_crater_diameter_spreading_clanet,
    log_spreading_ratio_clanet,
    log_spreading_ratio_laan,
    prefactor_sh_derived,
)
from .impact import Impact
from .kinematics import (
    G,
    drop_mass,
    energy_from_height,
    height_from_velocity,
    impact_energy,
    inverse_froude,
    log_pi_group,
    pi_group,
    reynolds,
    terminal_velocity,
    velocity_from_energy,
    velocity_from_height,
    weber,
)
from .laws import (
    LAWS,
    PAPER_AS_WRITTEN,
    PAPER_CONSTANTS,
    SHARED_CONSTANTS,
    Law,
    Param,
    get_law,
    law_table,
)
from .observables import (
    OBSERVABLES,
    SIZES,
    Observable,
    continuous,
    log_observables,
    log_transition_energy,
    measured_columns,
    sizes,
)
from .residue import (
    MARBLE_WIDTH,
    capillary_length,
    log_residue_diameter,
    log_residue_diameter_from_log,
    marble_volume,
)

__all__ = [
    "OBSERVABLES",
    "SIZES",
    "Observable",
    "continuous",
    "measured_columns",
    "sizes",
    "A_LAAN",
    "G",
    "LAWS",
    "MARBLE_WIDTH",
    "PAPER_AS_WRITTEN",
    "PAPER_CONSTANTS",
    "Impact",
    "JammingSolution",
    "Law",
    "Param",
    "SHARED_CONSTANTS",
    "capillary_length",
    "crater_depth",
    "drop_mass",
    "energy_conversion",
    "energy_from_height",
    "get_law",
    "law_table",
    "height_from_velocity",
    "imbibed_volume",
    "impact_energy",
    "inverse_froude",
    "jamming_energy",
    "jamming_ratio",
    "log_crater_diameter_power_e",
    "log_crater_diameter_quarter",
    "log_crater_diameter_sh",
    "log_crater_diameter_sh_derived",
    "log_crater_diameter_sh_free",
    "log_crater_diameter_spreading",
    "log_crater_diameter_spreading_clanet",
    "log_imbibed_volume",
    "log_pi_group",
    "log_observables",
    "log_residue_diameter",
    "log_residue_diameter_from_log",
    "log_spreading_ratio_clanet",
    "log_spreading_ratio_laan",
    "log_transition_energy",
    "marble_volume",
    "pi_group",
    "prefactor_sh_derived",
    "reynolds",
    "terminal_velocity",
    "velocity_from_energy",
    "velocity_from_height",
    "weber",
]

_JAMMING = (
    "JammingSolution",
    "imbibed_volume",
    "jamming_energy",
    "jamming_ratio",
    "log_imbibed_volume",
)  # the E* solver: JAX's, imported when first asked for


def __getattr__(name):
    if name in _JAMMING:
        from . import jamming

        return getattr(jamming, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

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
from .jamming import JammingSolution, imbibed_volume, jamming_energy, jamming_ratio, log_imbibed_volume
from .kinematics import (
    G,
    drop_mass,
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
from .laws import LAWS, PAPER_CONSTANTS, Law, get_law
from .residue import MARBLE_WIDTH, capillary_length, log_residue_diameter, marble_volume

__all__ = [
    "A_LAAN", "G", "LAWS", "MARBLE_WIDTH", "PAPER_CONSTANTS", "JammingSolution", "Law",
    "capillary_length", "crater_depth", "drop_mass", "energy_conversion", "get_law",
    "height_from_velocity", "imbibed_volume", "impact_energy", "inverse_froude",
    "jamming_energy", "jamming_ratio", "log_crater_diameter_power_e",
    "log_crater_diameter_quarter", "log_crater_diameter_sh", "log_crater_diameter_sh_derived",
    "log_crater_diameter_sh_free", "log_crater_diameter_spreading",
    "log_crater_diameter_spreading_clanet", "log_imbibed_volume", "log_pi_group",
    "log_residue_diameter", "log_spreading_ratio_clanet", "log_spreading_ratio_laan",
    "marble_volume", "pi_group", "prefactor_sh_derived", "reynolds", "terminal_velocity",
    "velocity_from_energy", "velocity_from_height", "weber",
]

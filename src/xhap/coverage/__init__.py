"""3GPP TR 38.901 UMa path loss, link budget and coverage (paper Sec. VI-A)."""

from .budget import coverage_probability, d_max, noise_floor_dbm, pl_max_db
from .uma import los_probability, pathloss_los, pathloss_nlos

__all__ = ["pathloss_los", "pathloss_nlos", "los_probability", "pl_max_db", "noise_floor_dbm",
           "coverage_probability", "d_max"]

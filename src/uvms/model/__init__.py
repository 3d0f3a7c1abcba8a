"""The plant: the paper's 9-DOF UVMS (Eqs. 1–3) with Fossen-style hydrodynamics."""

from .params import DOF_NAMES, DOF_UNITS, ArmParams, UVMSParams, VehicleParams
from .plant import UVMS, paper_uvms

__all__ = [
    "UVMS",
    "paper_uvms",
    "UVMSParams",
    "VehicleParams",
    "ArmParams",
    "DOF_NAMES",
    "DOF_UNITS",
]

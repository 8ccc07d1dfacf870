"""The SI units the interface contract uses, as FMI 2.0 BaseUnit exponents."""

from types import MappingProxyType

# name -> exponents of kg, m, s, A, K, mol, cd, rad (FMI 2.0 BaseUnit attributes)
UNITS = MappingProxyType({
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "kg": {"kg": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg.m2": {"kg": 1, "m": 2},
    "1/s": {"s": -1},
    "Hz": {"s": -1},
    "rad2/s5": {"rad": 2, "s": -5},
    "rad/m": {"rad": 1, "m": -1},
    "rad/(m.s)": {"rad": 1, "m": -1, "s": -1},
    "1/m2": {"m": -2},
    "1/rad2": {"rad": -2},
    "s2/rad2": {"s": 2, "rad": -2},
    "1": {},
})


def check_unit(unit: str | None) -> None:
    if unit is not None and unit not in UNITS:
        raise ValueError(f"unit {unit!r} is not defined in fmus/fmu_runtime/units.py")

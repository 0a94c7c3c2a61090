"""Internal-resistance battery pack (paper eq. 5, 6, 12).

Sign convention: battery power ``p_batt_w`` at the terminals, positive = discharging.
Voc and R are taken at the SOC at the start of the step (eq. 6); R is the discharge or
charge resistance by the sign of the power.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tracked_ems.errors import InputError
from tracked_ems.model.maps import ComponentMaps, interp_at
from tracked_ems.model.params import BatteryParams

FloatArray = NDArray[np.float64]

SECONDS_PER_HOUR = 3600.0


def soc_rate_per_s(voc_v: ArrayLike, r_ohm: ArrayLike, p_batt_w: ArrayLike, capacity_as: float) -> FloatArray:
    """Eq. (5): dSOC/dt = -(Voc - sqrt(Voc^2 - 4 R P_b)) / (2 R C_b), C_b in ampere-seconds."""
    voc = np.asarray(voc_v, dtype=float)
    r = np.asarray(r_ohm, dtype=float)
    p = np.asarray(p_batt_w, dtype=float)
    disc = voc**2 - 4.0 * r * p
    if np.any(disc < 0):
        raise InputError(f"battery power above the pack's maximum Voc^2/(4R): {np.max(p):.0f} W")
    return np.asarray(-(voc - np.sqrt(disc)) / (2.0 * r * capacity_as), dtype=np.float64)


def soc_next(
    soc: ArrayLike, voc_v: ArrayLike, r_ohm: ArrayLike, p_batt_w: ArrayLike, capacity_as: float, dt_s: float
) -> FloatArray:
    """Eq. (6): SOC(k+1) = SOC(k) + dt * eq. (5) at the step's start values."""
    return np.asarray(soc, dtype=float) + dt_s * soc_rate_per_s(voc_v, r_ohm, p_batt_w, capacity_as)


def battery_power_from_dsoc_w(
    dsoc: ArrayLike, voc_v: ArrayLike, r_ohm: ArrayLike, capacity_as: float, dt_s: float
) -> FloatArray:
    """Eq. (12): P_b = -Voc C_b dSOC - (C_b dSOC)^2 R, per second of step (current I = -C_b dSOC / dt)."""
    current_a = -capacity_as * np.asarray(dsoc, dtype=float) / dt_s
    return np.asarray(
        np.asarray(voc_v, dtype=float) * current_a - current_a**2 * np.asarray(r_ohm, dtype=float),
        dtype=np.float64,
    )


def terminal_voltage_v(voc_v: ArrayLike, r_ohm: ArrayLike, p_batt_w: ArrayLike) -> FloatArray:
    """Terminal voltage V = Voc - R I at power P = V I, with I the eq. (5) current
    (Voc - sqrt(Voc^2 - 4 R P)) / (2 R): V = (Voc + sqrt(Voc^2 - 4 R P)) / 2."""
    voc = np.asarray(voc_v, dtype=float)
    disc = voc**2 - 4.0 * np.asarray(r_ohm, dtype=float) * np.asarray(p_batt_w, dtype=float)
    if np.any(disc < 0):
        raise InputError(f"battery power above the pack's maximum Voc^2/(4R): {np.max(p_batt_w):.0f} W")
    return np.asarray(0.5 * (voc + np.sqrt(disc)), dtype=np.float64)


@dataclass(frozen=True)
class Battery:
    """The pack: tables from the derived maps, limits and capacity from the parameters."""

    params: BatteryParams
    soc_table: FloatArray
    voc_table_v: FloatArray
    r_dis_table_ohm: FloatArray
    r_chg_table_ohm: FloatArray
    # the tables as Python floats, for the one-SOC path of ``soc_next`` (plain float arithmetic)
    _soc_list: list[float] = field(init=False, repr=False, compare=False)
    _voc_list: list[float] = field(init=False, repr=False, compare=False)
    _r_dis_list: list[float] = field(init=False, repr=False, compare=False)
    _r_chg_list: list[float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name, table in (("_soc_list", self.soc_table), ("_voc_list", self.voc_table_v),
                            ("_r_dis_list", self.r_dis_table_ohm), ("_r_chg_list", self.r_chg_table_ohm)):
            object.__setattr__(self, name, np.asarray(table, dtype=np.float64).tolist())

    @classmethod
    def from_maps(cls, params: BatteryParams, maps: ComponentMaps) -> Battery:
        return cls(
            params, maps.battery_soc, maps.battery_voc_v, maps.battery_r_dis_ohm, maps.battery_r_chg_ohm
        )

    @property
    def capacity_as(self) -> float:
        return self.params.capacity_ah * SECONDS_PER_HOUR

    def voc_v(self, soc: ArrayLike) -> FloatArray:
        return np.asarray(
            np.interp(np.asarray(soc, dtype=float), self.soc_table, self.voc_table_v), dtype=np.float64
        )

    def r_ohm(self, soc: ArrayLike, p_batt_w: ArrayLike) -> FloatArray:
        """Discharge resistance for P >= 0, charge resistance for P < 0."""
        s = np.asarray(soc, dtype=float)
        r_dis = np.interp(s, self.soc_table, self.r_dis_table_ohm)
        r_chg = np.interp(s, self.soc_table, self.r_chg_table_ohm)
        return np.asarray(np.where(np.asarray(p_batt_w) >= 0.0, r_dis, r_chg), dtype=np.float64)

    def soc_next(self, soc: ArrayLike, p_batt_w: ArrayLike, dt_s: float) -> FloatArray:
        """Eq. (6) with this pack's Voc(SOC), R(SOC) and capacity.

        The same operations in the same order as the module's ``soc_next(soc, voc_v(soc), r_ohm(soc, p),
        ...)``, so the same bits, with fewer passes: Voc and both resistances are looked up once per
        SOC (as floats for one SOC: the plant, a DP rollout step), 4 R and 2 R C_b per SOC too."""
        cap = self.params.capacity_ah * SECONDS_PER_HOUR
        if isinstance(soc, float):
            voc: float | FloatArray = interp_at(soc, self._soc_list, self._voc_list)
            r_dis: float | FloatArray = interp_at(soc, self._soc_list, self._r_dis_list)
            r_chg: float | FloatArray = interp_at(soc, self._soc_list, self._r_chg_list)
            if isinstance(p_batt_w, float):
                r = r_dis if p_batt_w >= 0.0 else r_chg
                disc = voc * voc - 4.0 * r * p_batt_w
                if disc < 0:
                    raise InputError(f"battery power above the pack's maximum Voc^2/(4R): {p_batt_w:.0f} W")
                return np.asarray(soc + dt_s * (-(voc - math.sqrt(disc)) / (2.0 * r * cap)))
            s: float | FloatArray = soc
        else:
            s = np.asarray(soc, dtype=np.float64)
            voc = np.interp(s, self.soc_table, self.voc_table_v)
            r_dis = np.interp(s, self.soc_table, self.r_dis_table_ohm)
            r_chg = np.interp(s, self.soc_table, self.r_chg_table_ohm)
        p = np.asarray(p_batt_w, dtype=np.float64)
        discharging = p >= 0.0
        disc = np.where(discharging, 4.0 * r_dis, 4.0 * r_chg)  # 4 R, then 4 R P: as (4.0 * r) * p
        disc *= p
        np.subtract(voc * voc, disc, out=disc)  # voc**2 of an array is voc * voc
        if (disc < 0).any():
            raise InputError(f"battery power above the pack's maximum Voc^2/(4R): {np.max(p):.0f} W")
        rate = np.subtract(voc, np.sqrt(disc, out=disc), out=disc)
        rate /= np.where(discharging, -(2.0 * r_dis * cap), -(2.0 * r_chg * cap))  # -(a) / b is a / -b exactly
        rate *= dt_s
        rate += s
        return rate

    def terminal_voltage_v(self, soc: ArrayLike, p_batt_w: ArrayLike) -> FloatArray:
        """Terminal voltage at this SOC under ``p_batt_w`` (the open-circuit voltage at 0 W)."""
        return terminal_voltage_v(self.voc_v(soc), self.r_ohm(soc, p_batt_w), p_batt_w)

    def power_from_dsoc_w(self, soc: ArrayLike, dsoc: ArrayLike, dt_s: float) -> FloatArray:
        """Eq. (12) with this pack's tables (R chosen by the sign of dSOC)."""
        r = self.r_ohm(soc, -np.asarray(dsoc, dtype=float))
        return battery_power_from_dsoc_w(dsoc, self.voc_v(soc), r, self.capacity_as, dt_s)

    def charge_limit_w(self, soc: float) -> float:
        """Largest charging power magnitude accepted at this SOC (0 at the hard maximum)."""
        return 0.0 if soc >= self.params.soc_hard_max else self.params.p_charge_max_w

    def discharge_limit_w(self, soc: float) -> float:
        """Largest discharging power at this SOC (0 at the hard minimum)."""
        return 0.0 if soc <= self.params.soc_hard_min else self.params.p_discharge_max_w

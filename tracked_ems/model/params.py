"""Frozen parameter sets of the powertrain, loaded from ``config/vehicle.yaml``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tracked_ems.config import load_params
from tracked_ems.errors import InputError


@dataclass(frozen=True)
class VehicleParams:
    mass_kg: float
    g_mps2: float
    rolling_resistance: float
    drag_area_m2: float
    air_density_kgpm3: float
    steering_resistance: float
    track_ground_length_m: float
    eta_motor: float
    eta_transmission: float
    transmission_ratio: float
    wheel_radius_m: float
    motor_power_max_w: float
    motor_regen_power_max_w: float
    motor_force_max_n: float


@dataclass(frozen=True)
class EngineParams:
    source: str
    speed_scale: float
    torque_scale: float
    speed_max_rpm: float
    inertia_kgm2: float


@dataclass(frozen=True)
class GeneratorParams:
    source: str
    speed_scale: float
    torque_scale: float
    inertia_kgm2: float
    power_max_w: float


@dataclass(frozen=True)
class BatteryParams:
    source: str
    temperature_c: float
    n_series: int
    n_parallel: int
    capacity_ah: float
    p_discharge_max_w: float
    p_charge_max_w: float
    soc_hard_min: float
    soc_hard_max: float


@dataclass(frozen=True)
class Limits:
    soc_min: float
    soc_max: float
    soc_target: float
    soc_initial: float
    engine_speed_min_rpm: float
    engine_speed_max_rpm: float
    engine_speed_rate_max_rpm_per_s: float
    genset_power_max_w: float
    engine_stop_allowed: bool


@dataclass(frozen=True)
class PowertrainParams:
    vehicle: VehicleParams
    engine: EngineParams
    generator: GeneratorParams
    battery: BatteryParams
    limits: Limits

    def __post_init__(self) -> None:
        lim = self.limits
        if not 0.0 < lim.soc_min < lim.soc_target < lim.soc_max < 1.0:
            raise InputError(f"limits: need 0 < soc_min < soc_target < soc_max < 1, got {lim}")
        if not lim.soc_min <= lim.soc_initial <= lim.soc_max:
            raise InputError(f"limits: soc_initial {lim.soc_initial} outside [{lim.soc_min}, {lim.soc_max}]")
        if not 0.0 < lim.engine_speed_min_rpm < lim.engine_speed_max_rpm:
            raise InputError("limits: need 0 < engine_speed_min_rpm < engine_speed_max_rpm")
        if lim.engine_speed_rate_max_rpm_per_s <= 0 or lim.genset_power_max_w <= 0:
            raise InputError("limits: engine speed rate and genset power limits must be > 0")
        if not 0.0 < self.vehicle.eta_motor <= 1.0 or not 0.0 < self.vehicle.eta_transmission <= 1.0:
            raise InputError("vehicle: efficiencies must be in (0, 1]")
        for name in (
            "mass_kg",
            "g_mps2",
            "motor_power_max_w",
            "motor_regen_power_max_w",
            "motor_force_max_n",
        ):
            if getattr(self.vehicle, name) <= 0:
                raise InputError(f"vehicle.{name} must be > 0")
        bat = self.battery
        if bat.capacity_ah <= 0 or bat.n_series <= 0 or bat.n_parallel <= 0:
            raise InputError("battery: capacity and cell counts must be > 0")
        if bat.p_charge_max_w <= 0 or bat.p_discharge_max_w <= 0:
            raise InputError("battery: power limits are positive magnitudes")


def load_powertrain_params(path: Path | None = None) -> PowertrainParams:
    """All powertrain parameters from ``config/vehicle.yaml`` (or ``path``)."""
    sections = {
        "vehicle": VehicleParams,
        "engine": EngineParams,
        "generator": GeneratorParams,
        "battery": BatteryParams,
        "limits": Limits,
    }
    parts: dict[str, Any] = {
        name: load_params(cls, "vehicle", section=name, path=path) for name, cls in sections.items()
    }
    return PowertrainParams(**parts)

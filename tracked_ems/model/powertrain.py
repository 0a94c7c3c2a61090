"""The whole series-hybrid powertrain: parameters, maps, battery and genset, built once."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

from tracked_ems.model.battery import Battery
from tracked_ems.model.genset import Genset
from tracked_ems.model.maps import ComponentMaps, load_maps
from tracked_ems.model.params import PowertrainParams, load_powertrain_params


@dataclass(frozen=True)
class Powertrain:
    params: PowertrainParams
    maps: ComponentMaps
    battery: Battery
    genset: Genset

    @classmethod
    def build(cls, params: PowertrainParams, maps: ComponentMaps) -> Powertrain:
        return cls(params, maps, Battery.from_maps(params.battery, maps), Genset(params, maps))


@cache
def load_powertrain(config_file: Path | None = None, maps_folder: Path | None = None) -> Powertrain:
    """The powertrain from ``config/vehicle.yaml`` and the shipped maps (cached per arguments)."""
    return Powertrain.build(load_powertrain_params(config_file), load_maps(maps_folder))

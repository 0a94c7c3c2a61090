"""tracked_ems/params.py and the declarations on every parameter dataclass."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from tracked_ems.cli.params import parameter_rows, resolve
from tracked_ems.config import PARAMETER_FILES, config_path, load_params
from tracked_ems.errors import InputError
from tracked_ems.params import check_ranges, param, param_infos


def _classes() -> list[type]:
    return [resolve(target) for layout in PARAMETER_FILES.values() for target in layout.values()]


@pytest.mark.parametrize("cls", _classes(), ids=lambda c: c.__name__)
def test_every_parameter_field_declares_unit_range_and_description(cls: type) -> None:
    infos = param_infos(cls)  # raises for a field without param()
    hints = {f.name: f.type for f in dataclasses.fields(cls)}
    for name, info in infos.items():
        assert info.description.strip(), f"{cls.__name__}.{name}: no description"
        assert isinstance(info.unit, str)
        if hints[name] in ("float", "int", float, int):
            assert info.lo is not None or info.hi is not None, f"{cls.__name__}.{name}: no range"


@pytest.mark.parametrize("cls", _classes(), ids=lambda c: c.__name__)
def test_every_default_is_inside_its_range(cls: type) -> None:
    for field in dataclasses.fields(cls):
        info = param_infos(cls)[field.name]
        if field.default is not dataclasses.MISSING and isinstance(field.default, (int, float)) \
                and not isinstance(field.default, bool):
            assert info.contains(float(field.default)), f"{cls.__name__}.{field.name}"


def test_every_config_file_loads_and_its_values_are_in_range() -> None:
    rows = parameter_rows()
    files = {row[0] for row in rows}
    assert files == set(PARAMETER_FILES)
    assert all(config_path(f).is_file() for f in files)


def test_shipped_config_runs_the_declared_defaults() -> None:
    """One value per parameter: where a field has a default, the shipped YAML does not contradict it."""
    for file, section, name, value, _info in parameter_rows():
        cls = resolve(PARAMETER_FILES[file][section])
        default = {f.name: f.default for f in dataclasses.fields(cls)}[name]
        if default is not dataclasses.MISSING:
            assert value == default, f"config/{file}.yaml:{section}.{name} = {value!r}, the field says {default!r}"


def test_out_of_range_value_names_the_range(tmp_path: Path) -> None:
    from tracked_ems.ems.mpc import MpcParams

    path = tmp_path / "ems.yaml"
    path.write_text("ems:\n  ros__parameters:\n    mpc:\n      soc_points: 2\n")
    with pytest.raises(InputError, match=r"ems\.yaml:mpc: mpc\.soc_points = 2 outside its range \[3, 100000\]"):
        load_params(MpcParams, "ems", section="mpc", path=path)
    with pytest.raises(InputError, match=r"speed_planner\.v_max_mps = 0\.0 outside its range \(0, 50\] m/s"):
        from tracked_ems.planning.params import PlannerParams

        PlannerParams(v_max_mps=0.0)


@dataclasses.dataclass(frozen=True)
class _Demo:
    gain: float = param(1.0, unit="W", lo=0.0, lo_open=True, hi=2.0, description="a gain")
    mode: str = param("a", unit="", choices=("a", "b"), description="a mode")


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"gain": 0.0}, r"demo.gain = 0.0 outside its range \(0, 2\] W"),
    ({"gain": 2.5}, r"demo.gain = 2.5 outside"),
    ({"gain": float("nan")}, r"demo.gain = nan outside"),
    ({"mode": "c"}, r"demo.mode: unknown name 'c', expected one of a, b"),
])
def test_check_ranges(kwargs: dict[str, object], message: str) -> None:
    check_ranges(_Demo(), "demo")
    check_ranges(_Demo(gain=2.0), "demo")  # hi is inclusive
    with pytest.raises(InputError, match=message):
        check_ranges(_Demo(**kwargs), "demo")  # type: ignore[arg-type]

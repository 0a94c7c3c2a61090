"""The prediction data set (experiments, above sim): windows from driving real paths, split by path, cached.

Each path is driven several times ("variants"): variant 0 as given, the others with a
different driver seed and, in turn, the loop driven backwards, a synthetic smooth
grade profile and random stops with dwell, so the windows cover slopes and
stop-and-go. The measured history carries odometry noise; the target is the true
speed. Train, validation and test use different tracks. History-only windows come
from the recorded road cycles, scaled into the vehicle's speed range.

Builds are cached under ``.cache/prediction`` keyed by every parameter and the source
of the code that generates the data, so a change anywhere rebuilds.
"""

from __future__ import annotations

import hashlib
import json
import os
import zlib
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tracked_ems.errors import InputError
from tracked_ems.model.derive_maps import SHARED_DATA
from tracked_ems.planning.params import PlannerParams, load_planner_params
from tracked_ems.prediction.params import PredictorParams
from tracked_ems.prediction.windows import Windows, concat_windows, resample_trace_mps, windows_from_speeds
from tracked_ems.sim.drivers import drive_scenario
from tracked_ems.sim.motion import DriverParams, load_driver_params
from tracked_ems.sim.scenario import PathScenario, load_scenario
from tracked_ems.tables import read_table

FloatArray = NDArray[np.float64]

DATASET_VERSION = 2
SHARED_DATA_ENV = "TRACKED_EMS_SHARED_DATA"  # also where the planner benchmark finds its path
_NO_LIMIT_MPS = 100.0  # per-point speed limit outside the zones: the planner's global v_max applies
_PACKAGE = Path(__file__).resolve().parents[1]
# Code whose behaviour shapes the windows: a change in any of it invalidates the cache.
_SOURCES = (
    "experiments/dataset.py",
    "prediction/windows.py",
    "sim/drivers.py",
    "sim/motion.py",
    "sim/scenario.py",
)
_SOURCE_DIRS = ("planning",)


@dataclass(frozen=True)
class DatasetParams:
    """Which paths go where, how each is varied, and the sensor noise."""

    train_paths: tuple[str, ...] = (
        "tumftm_brandshatch_centerline",
        "tumftm_budapest_centerline",
        "tumftm_suzuka_centerline",
    )
    validation_paths: tuple[str, ...] = ("tumftm_oschersleben_centerline",)
    test_paths: tuple[str, ...] = ("tumftm_norisring_centerline", "tumftm_zandvoort_centerline")
    train_variants: int = 8
    eval_variants: int = 3
    speed_noise_mps: float = 0.05  # odometry noise on the measured history (std)
    hilly_share: float = 0.6  # share of the varied drives with a synthetic grade profile ...
    grade_std_max_rad: float = 0.05  # ... of std up to this
    grade_correlation_m: float = 150.0
    stops_share: float = 0.5  # share of the varied drives with random stops ...
    stops_per_km_max: float = 6.0  # ... up to this many per km
    dwell_min_s: float = 3.0
    dwell_max_s: float = 15.0
    zones_share: float = 0.5  # share of the varied drives with lower speed-limit zones ...
    zones_per_km_max: float = 3.0
    zone_length_min_m: float = 50.0
    zone_length_max_m: float = 300.0
    zone_speed_min_mps: float = 2.0
    zone_speed_max_mps: float = 6.0
    cycles_test: tuple[str, ...] = ("adv_nycc", "fs_us06")  # held out from the history-only training
    seed: int = 0


@dataclass(frozen=True)
class Dataset:
    """Windows with plan per split, plus history-only windows from road cycles."""

    train: Windows
    validation: Windows
    test: Windows
    cycles_train: Windows
    cycles_test: Windows


def shared_data_dir() -> Path:
    """``$TRACKED_EMS_SHARED_DATA`` or ``../shared/data`` beside the repository."""
    env = os.environ.get(SHARED_DATA_ENV)
    return Path(env) if env else SHARED_DATA


def path_file(name: str, paths_dir: Path | None = None) -> Path:
    """The CSV of a path name in the shared data (or a given folder)."""
    folder = paths_dir if paths_dir is not None else shared_data_dir() / "paths"
    return folder / f"{name}.csv"


def cycle_file(name: str, cycles_dir: Path | None = None) -> Path:
    """The CSV of a road cycle in the shared data (or a given folder)."""
    folder = cycles_dir if cycles_dir is not None else shared_data_dir() / "cycles"
    return folder / f"{name}.csv"


def variant_seed(name: str, variant: int, base_seed: int) -> int:
    """A stable seed per (path, variant): the same windows on every machine."""
    return int(zlib.crc32(f"{name}#{variant}#{base_seed}".encode()))


def _smooth_profile(
    rng: np.random.Generator, s_m: FloatArray, std: float, correlation_m: float
) -> FloatArray:
    """A smooth random profile along the path: white noise filtered in both directions, scaled to ``std``."""
    n = s_m.size
    spacing = float(np.median(np.diff(s_m))) if n > 1 else 1.0
    phi = float(np.exp(-spacing / correlation_m))
    x = rng.standard_normal(n)
    for order in (slice(None), slice(None, None, -1)):
        y = x[order].copy()
        for i in range(1, n):
            y[i] = phi * y[i - 1] + y[i]
        x = y[order]
    x -= x.mean()
    scale = float(np.std(x))
    return np.asarray(x * (std / scale if scale > 0 else 0.0), dtype=np.float64)


def vary_scenario(scenario: PathScenario, variant: int, params: DatasetParams, seed: int) -> PathScenario:
    """Variant 0: as given. Others draw, each with its probability: driven backwards, a hilly grade
    profile, random stops with dwell, and zones with a lower speed limit (as an autonomy stack sets them).
    """
    if variant == 0:
        return scenario
    rng = np.random.default_rng(seed)
    x, y = scenario.x_m, scenario.y_m
    grade, stop = scenario.grade_rad, scenario.stop_s
    rolling, v_max = scenario.rolling_resistance, scenario.v_max_mps
    if rng.random() < 0.5:
        x, y, grade, stop = x[::-1], y[::-1], -grade[::-1], stop[::-1]
        rolling = None if rolling is None else rolling[::-1]
        v_max = None if v_max is None else v_max[::-1]
    s = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))))
    km = s[-1] / 1000.0
    if rng.random() < params.hilly_share:
        std = rng.uniform(0.2, 1.0) * params.grade_std_max_rad
        grade = grade + _smooth_profile(rng, s, std, params.grade_correlation_m)
    if rng.random() < params.stops_share:
        stop = stop.copy()
        n_stops = int(rng.poisson(rng.uniform(0.1, 1.0) * params.stops_per_km_max * km))
        for index in rng.integers(1, s.size - 1, size=n_stops):
            stop[index] = rng.uniform(params.dwell_min_s, params.dwell_max_s)
    if rng.random() < params.zones_share:
        v_max = np.full(s.size, _NO_LIMIT_MPS) if v_max is None else v_max.copy()
        for _ in range(int(rng.poisson(rng.uniform(0.2, 1.0) * params.zones_per_km_max * km))):
            start = rng.uniform(0.0, s[-1])
            inside = (s >= start) & (
                s <= start + rng.uniform(params.zone_length_min_m, params.zone_length_max_m)
            )
            v_max[inside] = np.minimum(
                v_max[inside], rng.uniform(params.zone_speed_min_mps, params.zone_speed_max_mps)
            )
    return replace(
        scenario,
        x_m=np.ascontiguousarray(x),
        y_m=np.ascontiguousarray(y),
        grade_rad=np.ascontiguousarray(np.clip(grade, -0.3, 0.3)),
        rolling_resistance=None if rolling is None else np.ascontiguousarray(rolling),
        v_max_mps=None if v_max is None else np.ascontiguousarray(v_max),
        stop_s=np.ascontiguousarray(stop),
    )


@dataclass(frozen=True)
class _DriveJob:
    scenario_file: str
    variant: int
    dataset: DatasetParams
    predictor: PredictorParams
    planner: PlannerParams
    driver: DriverParams


def _drive_windows(job: _DriveJob) -> Windows:
    scenario = load_scenario(job.scenario_file)
    if not isinstance(scenario, PathScenario):
        raise InputError(
            f"{job.scenario_file}: a prediction data set needs path scenarios (x_m,y_m), not a trace"
        )
    seed = variant_seed(scenario.name, job.variant, job.dataset.seed)
    varied = vary_scenario(scenario, job.variant, job.dataset, seed)
    drive = drive_scenario(
        varied,
        dt_s=job.predictor.dt_s,
        horizon_steps=job.predictor.horizon_steps,
        seed=seed,
        planner_params=job.planner,
        driver_params=job.driver,
    )
    rng = np.random.default_rng(seed + 1)
    measured = np.maximum(
        drive.v_mps + job.dataset.speed_noise_mps * rng.standard_normal(drive.v_mps.size), 0.0
    )
    return windows_from_speeds(
        drive.v_mps,
        drive.plan_mps,
        job.predictor.history_steps,
        job.predictor.horizon_steps,
        scenario.name,
        measured_v_mps=measured,
    )


def drive_windows(
    scenario_files: Sequence[Path],
    variants: int,
    dataset: DatasetParams,
    predictor: PredictorParams,
    planner: PlannerParams | None = None,
    driver: DriverParams | None = None,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> Windows:
    """Windows from driving every path ``variants`` times (group label = the path's name)."""
    jobs = [
        _DriveJob(
            str(f), v, dataset, predictor, planner or load_planner_params(), driver or load_driver_params()
        )
        for f in scenario_files
        for v in range(variants)
    ]
    if not jobs:
        raise InputError("no paths to drive")
    parts: list[Windows] = []
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for part in pool.map(_drive_windows, jobs):
                parts.append(part)
                if progress is not None:
                    progress(len(parts), len(jobs))
    else:
        for job in jobs:
            parts.append(_drive_windows(job))
            if progress is not None:
                progress(len(parts), len(jobs))
    return concat_windows(parts)


def read_cycle(path: Path) -> tuple[FloatArray, FloatArray]:
    """(time_s, speed_mps) of a recorded cycle CSV (``time_s`` or ``cycle_sec``, ``speed_m_s``)."""
    table = read_table(path)
    if table.n_rows == 0:
        raise InputError(f"{path}: empty cycle")
    if "speed_m_s" not in table or not ("time_s" in table or "cycle_sec" in table):
        raise InputError(f"{path}: expected columns time_s|cycle_sec and speed_m_s, got {','.join(table.header)}")
    return table.column("time_s" if "time_s" in table else "cycle_sec"), table.column("speed_m_s")


def cycle_windows(path: Path, predictor: PredictorParams, gap_s: float = 1.5) -> Windows | None:
    """History-only windows of one cycle, scaled so its peak is the predictor's v_max; split at logging gaps."""
    t, v = read_cycle(path)
    peak = float(v.max())
    if peak > predictor.v_max_mps:
        v = v * (predictor.v_max_mps / peak)
    breaks = np.flatnonzero(np.diff(t) > gap_s * predictor.dt_s) + 1
    parts = []
    for seg_t, seg_v in zip(np.split(t, breaks), np.split(v, breaks)):
        if seg_t.size < predictor.horizon_steps + 2:
            continue
        speeds = resample_trace_mps(seg_t, seg_v, predictor.dt_s)
        if speeds.size > predictor.horizon_steps:
            parts.append(
                windows_from_speeds(speeds, None, predictor.history_steps, predictor.horizon_steps, path.stem)
            )
    return concat_windows(parts) if parts else None


def _source_digest() -> str:
    digest = hashlib.sha256()
    files = [_PACKAGE / name for name in _SOURCES]
    for folder in _SOURCE_DIRS:
        files.extend(sorted((_PACKAGE / folder).glob("*.py")))
    for file in files:
        digest.update(file.read_bytes())
    return digest.hexdigest()


_SPLIT_FIELDS = (
    "train_paths",
    "validation_paths",
    "test_paths",
    "cycles_test",
    "train_variants",
    "eval_variants",
)


def cache_key(
    dataset: DatasetParams,
    variants: int,
    predictor: PredictorParams,
    planner: PlannerParams,
    driver: DriverParams,
    files: Sequence[Path],
) -> str:
    """Hash of everything the windows depend on: parameters, code, and the input files' contents."""
    window = {k: getattr(predictor, k) for k in ("history_steps", "horizon_steps", "dt_s", "v_max_mps")}
    generation = {k: v for k, v in asdict(dataset).items() if k not in _SPLIT_FIELDS}
    payload = json.dumps(
        [DATASET_VERSION, generation, variants, window, asdict(planner), asdict(driver)],
        sort_keys=True,
        default=str,
    )
    digest = hashlib.sha256(payload.encode())
    digest.update(_source_digest().encode())
    for file in files:
        digest.update(file.name.encode())
        digest.update(file.read_bytes())
    return digest.hexdigest()[:16]


def save_windows(path: Path, windows: Windows) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {
        "history_mps": windows.history_mps,
        "target_mps": windows.target_mps,
        "group": np.array(windows.group),
    }
    if windows.plan_mps is not None:
        arrays["plan_mps"] = windows.plan_mps
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **arrays)  # type: ignore[arg-type]
    tmp.replace(path)


def load_windows(path: Path) -> Windows:
    with np.load(path) as data:
        plan = np.asarray(data["plan_mps"], dtype=np.float64) if "plan_mps" in data else None
        return Windows(
            np.asarray(data["history_mps"], dtype=np.float64),
            plan,
            np.asarray(data["target_mps"], dtype=np.float64),
            tuple(str(g) for g in data["group"]),
        )


def default_cache_dir() -> Path:
    """``.cache/prediction`` in the source tree (gitignored), or in the working directory when installed."""
    tree = _PACKAGE.parent
    base = tree if (tree / "setup.py").is_file() else Path.cwd()
    return base / ".cache" / "prediction"


def cached_drive_windows(
    scenario_files: Sequence[Path],
    variants: int,
    dataset: DatasetParams,
    predictor: PredictorParams,
    cache_dir: Path | None = None,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
    label: str = "drives",
) -> Windows:
    """``drive_windows`` through the cache (rebuilt when anything it depends on changed)."""
    planner, driver = load_planner_params(), load_driver_params()
    for file in scenario_files:
        if not file.is_file():
            raise InputError(f"{file}: path file not found")
    key = cache_key(dataset, variants, predictor, planner, driver, scenario_files)
    path = (cache_dir or default_cache_dir()) / f"{label}-{key}.npz"
    if path.is_file():
        return load_windows(path)
    windows = drive_windows(scenario_files, variants, dataset, predictor, planner, driver, workers, progress)
    save_windows(path, windows)
    return windows


def build_dataset(
    dataset: DatasetParams,
    predictor: PredictorParams,
    cache_dir: Path | None = None,
    workers: int = 1,
    progress: Callable[[str, int, int], None] | None = None,
    paths_dir: Path | None = None,
    cycles_dir: Path | None = None,
) -> Dataset:
    """All splits (cached): drives of the train / validation / test paths and the road-cycle windows."""

    def split(names: tuple[str, ...], variants: int, label: str) -> Windows:
        files = [path_file(n, paths_dir) for n in names]
        report = None if progress is None else (lambda done, total: progress(label, done, total))
        return cached_drive_windows(files, variants, dataset, predictor, cache_dir, workers, report, label)

    train = split(dataset.train_paths, dataset.train_variants, "train")
    validation = split(dataset.validation_paths, dataset.eval_variants, "validation")
    test = split(dataset.test_paths, dataset.eval_variants, "test")
    folder = cycles_dir if cycles_dir is not None else shared_data_dir() / "cycles"
    cycles_train: list[Windows] = []
    cycles_test: list[Windows] = []
    for file in sorted(folder.glob("*.csv")):
        windows = cycle_windows(file, predictor)
        if windows is not None:
            (cycles_test if file.stem in dataset.cycles_test else cycles_train).append(windows)
    if not cycles_train or not cycles_test:
        raise InputError(f"{folder}: need road cycles for both history-only splits")
    return Dataset(train, validation, test, concat_windows(cycles_train), concat_windows(cycles_test))

"""The one dynamic-programming engine behind global DP, MPC and ECMS (paper §III.B, eq. 7-17).

State: battery SOC and engine speed. Control: next engine speed (a grid speed within the
rate limit) and genset electric power (a grid level). Per transition: eq. (14) gives the
battery power P_b = P_req - P_g, eq. (6) the next SOC, eq. (15) the generator and engine
torques at the step's mean speed, eq. (16) the fuel. Infeasible transitions (envelopes,
battery power) cost +inf; leaving the SOC window (or a local SOC grid) costs a steep
linear penalty (``SOC_WINDOW_PENALTY_PER_SOC``) rather than +inf, and cost-to-go values are
capped at ``INFEASIBLE_COST``: with an interpolated cost-to-go, one +inf grid neighbour would
otherwise poison every state next to it (the usual DPM boundary problem).

Solved backward with the cost-to-go linearly interpolated over SOC (DPM style) and exact on
the speed grid; this reaches the same optimum as the paper's forward recursion (eq. 7-9,
17) on a grid but lets the SOC move by less than a grid cell per step, which a 1 s step
needs (60 kW for 1 s moves SOC by ~6e-4). ``decide`` then picks the first control from the
actual, off-grid state by one exact step plus the interpolated cost-to-go.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tracked_ems.config import load_params
from tracked_ems.errors import InputError
from tracked_ems.model.genset import RPM_TO_RADPS
from tracked_ems.model.powertrain import Powertrain
from tracked_ems.params import check_ranges, param

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

INFEASIBLE_COST = 1e9  # cost-to-go of states with no feasible control; finite so interpolation stays sane
SOC_WINDOW_PENALTY_PER_SOC = 1e6  # g per unit SOC beyond the EMS window (~100x the fuel value of charge)
STAGE_BLOCK = 128  # stages whose battery transitions are computed together in the backward pass
# What one DP may take: memory for its arrays (``dp_memory_bytes``), and for a controller that
# solves one every step, the time of a solve: its element operations (``dp_work_elements``) at
# DP_ELEMENTS_PER_S. Measured here (2 shared cores): 1.4e8/s on the default grid, 2.8e7/s at
# 7.6e7 elements (a ~1 s solve), 1.3e7/s with GB-size temporaries; so a grid refused for a 1 s
# period would really take more than ~1.5 s.
DP_MEMORY_BUDGET_BYTES = 2 * 1024**3
DP_ELEMENTS_PER_S = 5e7
_BYTES = 8  # float64 / int64


@dataclass(frozen=True)
class DpGrid:
    """Grid sizes: engine speed points over the speed range, genset power levels over [0, P_max]."""

    speed_points: int = param(12, unit="", lo=2, hi=10_000,
                              description="DP engine speed grid over [engine_speed_min_rpm, engine_speed_max_rpm]")
    power_points: int = param(41, unit="", lo=2, hi=10_000,
                              description="DP genset electric power levels over [0, genset_power_max_w]")

    def __post_init__(self) -> None:
        check_ranges(self, "dp_grid")


def dp_speed_offsets(grid: DpGrid, powertrain: Powertrain, dt_s: float) -> int:
    """Engine speed moves one step may make on the grid (as ``DpEngine`` counts them, with margin)."""
    lim = powertrain.params.limits
    step_rpm = (lim.engine_speed_max_rpm - lim.engine_speed_min_rpm) / (grid.speed_points - 1)
    max_offset = int(np.floor(lim.engine_speed_rate_max_rpm_per_s * dt_s / step_rpm + 1e-9))
    return int(min(2 * max_offset + 3, grid.speed_points + 2))


def dp_memory_bytes(stages: int, soc_points: int, speed_points: int, power_points: int, offsets: int) -> int:
    """Peak bytes of one DP solve: the cost-to-go (stages + 1) x SOC x speed, the transition tables and
    their construction temporaries (speed x offsets x power, ~8 arrays), one stage's gather and sum
    (SOC x speed x offsets x power, 2 arrays) and a block of battery steps (4 arrays)."""
    values = (stages + 1) * soc_points * speed_points
    transitions = 8 * speed_points * offsets * power_points
    stage = 2 * soc_points * speed_points * offsets * power_points + soc_points * speed_points * power_points
    battery = 4 * min(max(stages, 1), STAGE_BLOCK) * soc_points * power_points
    return _BYTES * (values + transitions + stage + battery)


def dp_work_elements(stages: int, soc_points: int, speed_points: int, power_points: int, offsets: int) -> int:
    """Element operations of one backward pass: every stage visits SOC x speed x offsets x power."""
    return stages * soc_points * speed_points * offsets * power_points


def check_dp_size(where: str, stages: int, soc_points: int, grid: DpGrid, powertrain: Powertrain, dt_s: float,
                  period_s: float | None = None, names: str = "") -> None:
    """Refuse a DP whose arrays would not fit ``DP_MEMORY_BUDGET_BYTES`` or, with ``period_s`` (a
    controller's step), whose solve could not finish within it; the message gives the estimate."""
    offsets = dp_speed_offsets(grid, powertrain, dt_s)
    sizes = (stages, soc_points, grid.speed_points, grid.power_points, offsets)
    shape = (f"{stages} stages x {soc_points} SOC x {grid.speed_points} speed x {grid.power_points} power points"
             + (f" ({names})" if names else ""))
    need = dp_memory_bytes(*sizes)
    if need > DP_MEMORY_BUDGET_BYTES:
        raise InputError(f"{where}: {shape} ~ {need / 2**30:.1f} GiB, over the "
                         f"{DP_MEMORY_BUDGET_BYTES / 2**30:g} GiB budget")
    if period_s is not None:
        solve_s = dp_work_elements(*sizes) / DP_ELEMENTS_PER_S
        if solve_s > period_s:
            raise InputError(f"{where}: {shape} ~ {solve_s:.1f} s per solve, longer than the {period_s:g} s "
                             "control period")


def load_dp_grid() -> DpGrid:
    """The default grid (``config/ems.yaml``, section ``dp_grid``)."""
    return load_params(DpGrid, "ems", section="dp_grid")


@dataclass(frozen=True)
class StageCost:
    """Eq. (4) per step: w_fuel * fuel_g + w_soc_per_s * (SOC - SOC_target)^2 * dt."""

    w_fuel: float = 1.0
    w_soc_per_s: float = 0.0
    soc_target: float = 0.7


@dataclass(frozen=True)
class Transitions:
    """Genset transitions from one or more start speeds to reachable grid speeds, per power level."""

    end_index: IntArray  # (starts, offsets) index into the speed grid, -1 where unreachable
    fuel_g: FloatArray  # (starts, offsets, powers), +inf where infeasible
    generator_torque_nm: FloatArray  # (starts, offsets, powers)


@dataclass(frozen=True)
class Choice:
    """The best first control from a state."""

    end_speed_rpm: float
    generator_torque_nm: float
    p_gen_w: float
    fuel_g: float
    soc_next: float
    cost: float


@dataclass(frozen=True)
class Rollout:
    """The optimal trajectory read forward from a cost-to-go (paper: the reverse search)."""

    soc: FloatArray  # (N+1,)
    engine_speed_rpm: FloatArray  # (N+1,) at step boundaries
    generator_torque_nm: FloatArray  # (N,)
    p_gen_w: FloatArray  # (N,)
    fuel_g: FloatArray  # (N,)
    feasible: bool


@dataclass(frozen=True)
class CostToGo:
    soc_grid: FloatArray  # (n_soc,)
    values: FloatArray  # (stages + 1, n_soc, n_speed)


class DpEngine:
    """Precomputes genset transitions on the speed x power grid; solves and decides on demand."""

    def __init__(self, powertrain: Powertrain, grid: DpGrid, dt_s: float = 1.0) -> None:
        if not dt_s > 0:
            raise InputError(f"DP step dt_s must be > 0, got {dt_s}")
        check_dp_size("dp_grid", 0, 1, grid, powertrain, dt_s, names="dp_grid.speed_points, dp_grid.power_points")
        lim = powertrain.params.limits
        self.powertrain = powertrain
        self.grid = grid
        self.dt_s = dt_s
        self.speed_grid_rpm = np.linspace(
            lim.engine_speed_min_rpm, lim.engine_speed_max_rpm, grid.speed_points
        )
        self.power_grid_w = np.linspace(0.0, powertrain.genset.power_max_w, grid.power_points)
        step_rpm = float(self.speed_grid_rpm[1] - self.speed_grid_rpm[0])
        self.max_offset = int(np.floor(lim.engine_speed_rate_max_rpm_per_s * dt_s / step_rpm + 1e-9))
        full = self.transitions_from(self.speed_grid_rpm)
        used = np.isfinite(full.fuel_g).any(axis=(0, 2))  # grid starts never need the off-grid margin
        self.grid_transitions = Transitions(
            full.end_index[:, used], full.fuel_g[:, used], full.generator_torque_nm[:, used]
        )
        self._grid_end = np.clip(self.grid_transitions.end_index, 0, None)  # (n_speed, n_off)

    def transitions_from(self, start_rpm: FloatArray) -> Transitions:
        """Eq. (15)-(16) for every start speed, reachable grid end speed and power level."""
        gs = self.powertrain.genset
        starts = np.atleast_1d(np.asarray(start_rpm, dtype=float))
        rate_max = self.powertrain.params.limits.engine_speed_rate_max_rpm_per_s
        nearest = np.rint(
            (starts - self.speed_grid_rpm[0]) / (self.speed_grid_rpm[1] - self.speed_grid_rpm[0])
        )
        offsets = np.arange(-self.max_offset - 1, self.max_offset + 2)
        end_index = nearest.astype(np.int64)[:, None] + offsets[None, :]
        in_grid = (end_index >= 0) & (end_index < self.speed_grid_rpm.size)
        end_rpm = self.speed_grid_rpm[np.clip(end_index, 0, self.speed_grid_rpm.size - 1)]
        reachable = in_grid & (np.abs(end_rpm - starts[:, None]) <= rate_max * self.dt_s + 1e-6)
        mean_rpm = 0.5 * (starts[:, None] + end_rpm)
        inertia_nm = RPM_TO_RADPS * gs.inertia_kgm2 * (end_rpm - starts[:, None]) / self.dt_s
        torque = gs.generator_torque_for_power_nm(mean_rpm.ravel(), self.power_grid_w).reshape(
            *mean_rpm.shape, self.power_grid_w.size
        )
        engine_nm = torque + inertia_nm[..., None]
        ok = (
            reachable[..., None]
            & (torque <= gs.maps.generator_max_torque_nm(mean_rpm)[..., None] + 1e-9)
            & (engine_nm <= gs.maps.engine_max_torque_nm(mean_rpm)[..., None] + 1e-9)
            & (engine_nm >= -1e-9)
        )
        safe_torque = np.where(ok, torque, 0.0)
        fuel = gs.fuel_rate_gps(
            np.broadcast_to(mean_rpm[..., None], torque.shape), np.where(ok, engine_nm, 0.0)
        )
        return Transitions(
            np.where(reachable, end_index, -1), np.where(ok, fuel * self.dt_s, np.inf), safe_torque
        )

    def battery_step(self, soc: FloatArray, p_req_w: float | FloatArray) -> FloatArray:
        """Eq. (14) + (6): next SOC for each demand, SOC and power level, NaN where infeasible.

        Shape (soc, powers) for one demand, (demands, soc, powers) for a sequence. Regenerated
        power the battery cannot take goes to the brakes; otherwise the battery power must be
        within its charge and discharge limits.
        """
        bat = self.powertrain.battery
        demand = np.asarray(p_req_w, dtype=float)
        p_raw = demand[..., None] - self.power_grid_w  # (..., powers)
        brake_room = np.maximum(0.0, -demand)[..., None]
        p_batt = np.maximum(p_raw, -bat.params.p_charge_max_w)
        ok = (p_raw >= -bat.params.p_charge_max_w - brake_room) & (p_batt <= bat.params.p_discharge_max_w)
        s = np.asarray(soc, dtype=float)[:, None]
        nxt = bat.soc_next(s, p_batt[..., None, :], self.dt_s)
        return np.asarray(np.where(ok[..., None, :], nxt, np.nan), dtype=np.float64)

    @staticmethod
    def _soc_interp(soc_grid: FloatArray, soc: FloatArray) -> tuple[IntArray, FloatArray, FloatArray]:
        """Linear interpolation of a cost-to-go at ``soc``: lower indices, weights and an additive term.

        Beyond the grid (grids lie inside the EMS window, so this includes leaving the window):
        the boundary value plus the steep window penalty; NaN SOC (infeasible battery power): +inf.
        """
        x = np.clip(soc, soc_grid[0], soc_grid[-1])
        idx = np.clip(np.searchsorted(soc_grid, x) - 1, 0, soc_grid.size - 2)
        w = (x - soc_grid[idx]) / (soc_grid[idx + 1] - soc_grid[idx])
        extra = np.where(np.isnan(soc), np.inf, SOC_WINDOW_PENALTY_PER_SOC * np.abs(soc - x))
        return idx, np.where(np.isnan(soc), 0.0, w), extra

    @staticmethod
    def _interp_values(values: FloatArray, interp: tuple[IntArray, FloatArray, FloatArray]) -> FloatArray:
        """values (n_soc, n_speed) at the interpolation points -> (*points, n_speed)."""
        idx, w, extra = interp
        lo = values[idx]
        return np.asarray(lo + w[..., None] * (values[idx + 1] - lo) + extra[..., None], dtype=np.float64)

    def _stage_values(self, values_next: FloatArray, interp: tuple[IntArray, FloatArray, FloatArray],
                      soc_cost: FloatArray, w_fuel: float) -> FloatArray:
        """One backward step (eq. 9/17): V_k(SOC_i, n_a) = min over (n_b, P_u) of L + V_{k+1}."""
        v_next = self._interp_values(values_next, interp).transpose(0, 2, 1)  # (n_soc, n_speed_next, n_pow)
        gathered = v_next[:, self._grid_end, :]  # (n_soc, n_speed, n_off, n_pow), contiguous for the min
        q = self.grid_transitions.fuel_g * w_fuel + gathered
        best = np.minimum(q.reshape(q.shape[0], q.shape[1], -1).min(axis=2), INFEASIBLE_COST)
        return np.asarray(best + soc_cost[:, None], dtype=np.float64)

    def backward(
        self, p_req_w: FloatArray, soc_grid: FloatArray, terminal: FloatArray, cost: StageCost | None = None
    ) -> CostToGo:
        """Cost-to-go for stages 0..N given the demand of each stage and the terminal cost over SOC.

        Battery transitions and their interpolation weights do not depend on the cost-to-go, so
        they are computed for blocks of stages at once; the recursion itself is one gather and
        one min per stage.
        """
        stage_cost = cost if cost is not None else StageCost()
        demand = np.asarray(p_req_w, dtype=float)
        if demand.ndim != 1 or not np.all(np.isfinite(demand)):
            raise InputError("DP: demand must be a finite 1-D sequence of powers in W")
        grid = np.asarray(soc_grid, dtype=float)
        if grid.size < 2 or np.any(np.diff(grid) <= 0):
            raise InputError("DP: SOC grid must have >= 2 strictly increasing points")
        values = np.empty((demand.size + 1, grid.size, self.speed_grid_rpm.size))
        values[-1] = np.asarray(terminal, dtype=float).reshape(grid.size, -1)
        soc_cost = stage_cost.w_soc_per_s * (grid - stage_cost.soc_target) ** 2 * self.dt_s
        for block_end in range(demand.size, 0, -STAGE_BLOCK):
            block = np.arange(max(0, block_end - STAGE_BLOCK), block_end)
            idx, w, extra = self._soc_interp(grid, self.battery_step(grid, demand[block]))
            for j in range(block.size - 1, -1, -1):
                k = int(block[j])
                values[k] = self._stage_values(values[k + 1], (idx[j], w[j], extra[j]), soc_cost,
                                               stage_cost.w_fuel)
        return CostToGo(grid, values)

    def rollout(
        self, ctg: CostToGo, p_req_w: FloatArray, soc: float, speed_rpm: float, cost: StageCost | None = None
    ) -> Rollout:
        """Apply ``decide`` stage after stage from the actual start state."""
        n = len(ctg.values) - 1
        socs, speeds = np.full(n + 1, np.nan), np.full(n + 1, np.nan)
        torque, power, fuel = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
        socs[0], speeds[0] = soc, speed_rpm
        for k in range(n):
            choice = self.decide(ctg.values[k + 1], ctg.soc_grid, float(p_req_w[k]), socs[k], speeds[k], cost)
            if choice is None:
                return Rollout(socs, speeds, torque, power, fuel, False)
            socs[k + 1], speeds[k + 1] = choice.soc_next, choice.end_speed_rpm
            torque[k], power[k], fuel[k] = choice.generator_torque_nm, choice.p_gen_w, choice.fuel_g
        return Rollout(socs, speeds, torque, power, fuel, True)

    def decide(
        self,
        values_next: FloatArray,
        soc_grid: FloatArray,
        p_req_w: float,
        soc: float,
        speed_rpm: float,
        cost: StageCost | None = None,
    ) -> Choice | None:
        """Best first control from the actual state (SOC and engine speed off the grid); None if infeasible."""
        stage_cost = cost if cost is not None else StageCost()
        on_grid = int(np.argmin(np.abs(self.speed_grid_rpm - speed_rpm)))
        if abs(self.speed_grid_rpm[on_grid] - speed_rpm) < 1e-6:
            g = self.grid_transitions
            tr = Transitions(
                g.end_index[on_grid : on_grid + 1],
                g.fuel_g[on_grid : on_grid + 1],
                g.generator_torque_nm[on_grid : on_grid + 1],
            )
        else:
            tr = self.transitions_from(np.array([speed_rpm]))
        soc_next = self.battery_step(np.array([soc]), p_req_w)[0]  # (n_pow,)
        v_next = self._interp_values(values_next, self._soc_interp(soc_grid, soc_next))  # (n_pow, n_speed)
        end = tr.end_index[0]
        q = stage_cost.w_fuel * tr.fuel_g[0] + np.where(
            end[:, None] >= 0, v_next[:, np.clip(end, 0, None)].T, np.inf
        )
        flat = int(np.argmin(q))
        if not q.flat[flat] < INFEASIBLE_COST:
            return None
        d, u = np.unravel_index(flat, q.shape)
        return Choice(
            end_speed_rpm=float(self.speed_grid_rpm[end[d]]),
            generator_torque_nm=float(tr.generator_torque_nm[0, d, u]),
            p_gen_w=float(self.power_grid_w[u]),
            fuel_g=float(tr.fuel_g[0, d, u]),
            soc_next=float(soc_next[u]),
            cost=float(q[d, u]),
        )

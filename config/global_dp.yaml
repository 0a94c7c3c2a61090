# Global DP (tracked_ems/ems/global_dp.py, GlobalDpParams): the offline optimum every strategy is
# scored against. Not a node's parameters: the ems node runs the MPC on the same DP engine (dp_grid
# in ems.yaml is shared by both).
global_dp:
  soc_points: 81                      # second pass, over the band the optimal SOC uses (+ final-SOC node)
  coarse_soc_points: 21               # first pass, over [soc_min, soc_max]
  band_margin_soc: 0.01               # margin around the first pass's SOC band
  terminal_penalty_g_per_soc: 200000.0  # |SOC_N - SOC_final| penalty, ~40x the fuel value of charge

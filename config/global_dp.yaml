# Global DP (GlobalDpParams): the offline optimum every strategy is scored against. Not a node's
# parameters; it shares dp_grid of ems.yaml with the MPC.
global_dp:
  soc_points: 81
  coarse_soc_points: 21
  band_margin_soc: 0.01
  terminal_penalty_g_per_soc: 200000.0  # ~40x the fuel value of charge

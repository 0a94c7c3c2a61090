# Parameters of the ems node (ROS 2 parameter file). Each section maps 1:1 to a core dataclass:
# rule -> tracked_ems.ems.rule.RuleParams. Nested keys become dotted ROS parameters (rule.soc_gain_w).
ems:
  ros__parameters:
    rule:
      soc_gain_w: 600000.0   # power-following rule: W of extra genset power per unit SOC below target

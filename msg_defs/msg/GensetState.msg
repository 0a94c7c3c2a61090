# Measured (or simulated) state of the engine-generator set.
# Topic: /vehicle/genset_state (vehicle / plant sim -> EMS).
std_msgs/Header header

# engine (= generator) shaft speed [rpm]
float64 engine_speed_rpm
# engine brake torque [N*m]
float64 engine_torque_nm
# generator torque [N*m], >= 0 while generating
float64 generator_torque_nm
# engine fuel mass flow [g/s]
float64 fuel_rate_gps
# electrical power delivered to the DC bus [W]
float64 genset_power_w

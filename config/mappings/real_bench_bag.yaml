# Mapping of a recording (rosbag2/MCAP) from a real bench whose driver publishes other
# topic names and units: Float64 pressures in bar gauge, a JointState with two joints of
# which the cylinder is 'piston', the valve command as a percentage of full opening.
format: bag
actuator: cylinder
signals:
  p_a: {topic: /rig/pressure_a_bar, field: data, unit: bar, pressure: gauge}
  p_b: {topic: /rig/pressure_b_bar, field: data, unit: bar, pressure: gauge}
  p_supply: {topic: /rig/supply, field: fluid_pressure, unit: Pa, pressure: absolute}
  position: {topic: /rig/joint_states, field: 'position[piston]', unit: m}
  velocity: {topic: /rig/joint_states, field: 'velocity[piston]', unit: m/s}
  command:
    topic: /rig/valve_percent
    field: data
    unit: '%'
    scale: {from: [0 %, 100 %], to: [0 V, 10 V]}
ignore: [/rig/temperature]

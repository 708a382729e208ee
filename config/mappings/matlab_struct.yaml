# Mapping of a MATLAB .mat file (v5 or v7.3) holding a struct `meas` with a shared
# time vector in ms and one vector per sensor; pressures in bar gauge, stroke in mm.
# A matrix variable would be mapped with `column: data, index: 3` (or 'data(:,3)').
format: mat
actuator: cylinder
time:
  column: meas.t
  unit: ms
signals:
  command: {column: meas.u, unit: V}
  p_a: {column: meas.pA, unit: bar, pressure: gauge}
  p_b: {column: meas.pB, unit: bar, pressure: gauge}
  p_supply: {column: meas.pS, unit: bar, pressure: gauge}
  position: {column: meas.x, unit: mm}
  velocity: {column: meas.v, unit: mm/s}

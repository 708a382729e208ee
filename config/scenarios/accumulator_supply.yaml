description: pump with a bladder accumulator on the pump line (chapter Eq. 2.120-2.124),
  charged from its precharge with the valve shut, then a full cylinder stroke at 2.5 s
  drawing on it
bench: ../bench.yaml
circuit: open_loop
duration: 5 s
rate: 1000 Hz
output_rate: 1000 Hz
bench_overrides:
  supply:
    type: pump
    pressure: 50 bar                 # start at the precharge: the accumulator empty
    pump: {displacement: 4 cm^3/rev}   # a small pump (5.5 l/min) the accumulator helps
    relief: {cracking_pressure: 150 bar, full_flow_pressure: 160 bar}
    accumulator: {parameters: accumulator, initial_oil_volume: 0 l}
  cylinder: {initial_position: 20 mm, initial_pressure_a: 0 bar, initial_pressure_b: 0 bar}
stimulus:
  kind: steps
  initial: 0 V
  steps: [[2.5 s, 10 V], [4.0 s, 0 V]]
plot: [supply, flows, position, command]   # simulate --plot: the accumulator charging and then feeding the stroke

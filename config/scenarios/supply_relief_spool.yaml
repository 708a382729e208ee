description: pump with the dynamic spool relief valve (chapter Eq. 2.61-2.74); the
  directional valve shut, then opened at 0.5 s and shut again at 1.2 s - the supply
  pressure's response
bench: ../bench.yaml
circuit: open_loop
duration: 2 s
rate: 1000 Hz
output_rate: 1000 Hz
bench_overrides:
  supply:
    type: pump
    relief_valve: {model: spool, parameters: relief_valve_spool}
  cylinder: {initial_position: 50 mm}
stimulus:
  kind: steps
  initial: 0 V
  steps: [[0.5 s, 4 V], [1.2 s, 0 V]]
plot: [supply, flows, command]             # simulate --plot: the supply pressure's response

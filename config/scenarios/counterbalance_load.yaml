description: a 10 kN load (pushing the piston in) held by a counterbalance valve in line
  A (chapter Eq. 2.105-2.109), then lowered from 1 s by opening the directional valve
  P->B, A->T - the pilot (line B) opens the counterbalance valve - and held again at 2 s
bench: ../bench.yaml
circuit: open_loop
duration: 3.5 s
rate: 1000 Hz
output_rate: 1000 Hz
bench_overrides:
  cylinder: {load_force: 10 kN, initial_position: 250 mm}
  lines:
    a:
      counterbalance: {parameters: counterbalance_valve}
      line_volume: 0.05 l
stimulus:
  kind: steps
  initial: 0 V
  steps: [[1.0 s, -1.5 V], [2.0 s, 0 V]]
plot: [pressures, position, velocity, command]   # simulate --plot: the load held, lowered, held

description: a crane boom lowered and held - its load along the stroke (gravity through
  the linkage and its inertia reduced to the rod, hydrobench.model.load) held by a
  counterbalance valve in line A and a float-centre valve (hydrobench.model.valve);
  lowered from 1 s by P->B, A->T at -2 V, held again at 1.8 s with A and B vented to tank.
  The counterbalance pilot is fed through a damping orifice, as on real valves; with a
  compensated valve (valve.compensator_pressure_drop or valve.compensator) and an undamped
  pilot the lowering oscillates - a physical instability, docs/stability.md
bench: ../bench.yaml
circuit: open_loop
duration: 4.5 s
rate: 1000 Hz
output_rate: 1000 Hz
plot: [pressures, position, velocity, command]   # simulate --plot: held, lowered, held
bench_overrides:
  valve: {centre: float, centre_lap: 1 V}
  cylinder:
    initial_position: 250 mm
    load_table:
      position: [0, 100, 200, 300]          # mm
      force: [6.5, 7.5, 8.5, 9.3]           # kN, the boom's moment rising as it lowers
      mass: [600, 500, 400, 350]            # kg, the boom's inertia reduced to the rod
  friction: {static_force: 300 N, coulomb_force: 250 N}
  lines:
    a:
      counterbalance: {parameters: counterbalance_valve, pilot_orifice: 0.05 mm, pilot_volume: 5 cm^3}
      line_volume: 0.05 l
stimulus:
  kind: steps
  initial: 0 V
  steps: [[1.0 s, -2 V], [1.8 s, 0 V]]

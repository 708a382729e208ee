description: valve benchmark, -10 V to +10 V in 20 s with ports A and B held at 50 bar
bench: ../bench.yaml
circuit: valve_test
duration: 20 s
output_rate: 100 Hz
valve_test: {pressure_a: 50 bar, pressure_b: 50 bar}
stimulus: {kind: ramp, start_value: -10 V, end_value: 10 V, start: 0 s, end: 20 s}

description: friction force against velocity, the Stribeck curve (velocity imposed)
bench: ../bench.yaml
circuit: friction_test
duration: 20 s
output_rate: 100 Hz
stimulus: {kind: ramp, start_value: -0.2 m/s, end_value: 0.2 m/s, start: 0 s, end: 20 s}

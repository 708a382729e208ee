description: the slides' test, -2 V at 2.923 s, 0 V at 4.117 s
bench: ../bench.yaml
circuit: open_loop
duration: 6 s
rate: 1000 Hz
output_rate: 1000 Hz
stimulus:
  kind: steps
  initial: 0 V
  steps: [[2.923 s, -2 V], [4.117 s, 0 V]]

description: cylinder position servo (circuit 2), P control, 50 mm step from mid-stroke
bench: ../bench.yaml
circuit: position_servo
duration: 3 s
stimulus: {kind: steps, initial: 150 mm, steps: [[0.5 s, 200 mm], [1.75 s, 150 mm]]}
controller: {kp: 200}          # V/m: 10 V at 50 mm error

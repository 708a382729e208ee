description: hydraulic motor velocity servo (circuit 3), P control, step to 1000 rpm
bench: ../bench.yaml
bench_overrides: {actuator: motor}
circuit: motor_velocity_servo
duration: 2 s
stimulus: {kind: steps, initial: 0 rpm, steps: [[0.2 s, 1000 rpm], [1.2 s, 500 rpm]]}
controller: {kp: 0.02}         # V per rad/s

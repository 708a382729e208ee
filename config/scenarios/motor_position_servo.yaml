description: hydraulic motor position servo (circuit 3), P control, two turns
bench: ../bench.yaml
bench_overrides: {actuator: motor}
circuit: motor_position_servo
duration: 3 s
stimulus: {kind: steps, initial: 0 rad, steps: [[0.2 s, 12.566 rad]]}
controller: {kp: 0.37}         # V per rad: Ziegler-Nichols P, 0.5 Ku with Ku = 0.73 V/rad (`hydrobench tune`)

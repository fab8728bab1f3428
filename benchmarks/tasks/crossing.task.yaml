# Each robot goes to the far side; two round obstacles sit near the crossing point.
network: crossing
goals:
  r1: {center: [3, 0.2], radius: 0.3}
  r2: {lo: [-0.3, 2.7], hi: [0.3, 3.3]}
  r3: {center: [-2.5, -2.5], radius: 0.4}
obstacles:
  - {center: [0.9, 0.9], radius: 0.6}
  - {center: [-1, -0.8], radius: 0.5}
separation: 0.4
horizons: 25

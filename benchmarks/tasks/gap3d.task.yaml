# The drones pass a wall at x in [0, 0.4] through its square hole |y|, |z| < 0.9.
network: gap3d
goals:
  d1: {center: [3, 0.6, 0.6], radius: 0.35}
  d2: {center: [3, -0.6, 0.6], radius: 0.35}
  d3: {center: [3, -0.6, -0.6], radius: 0.35}
  d4: {center: [3, 0.6, -0.6], radius: 0.35}
obstacles:
  - {lo: [0, -4, -4], hi: [0.4, -0.9, 4]}
  - {lo: [0, 0.9, -4], hi: [0.4, 4, 4]}
  - {lo: [0, -0.9, -4], hi: [0.4, 0.9, -0.9]}
  - {lo: [0, -0.9, 0.9], hi: [0.4, 0.9, 4]}
separation: 0.3
horizons: 20

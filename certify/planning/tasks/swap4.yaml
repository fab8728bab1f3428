# Four agents exchange corners around a central obstacle, keeping 0.3 from their neighbours.
network: swap4
goals:
  a1: {center: [3, 3], radius: 0.4}
  a2: {center: [-3, 3], radius: 0.4}
  a3: {center: [-3, -3], radius: 0.4}
  a4: {center: [3, -3], radius: 0.4}
obstacles:
  - {center: [0, 0], radius: 1}
separation: 0.3
horizons: 30

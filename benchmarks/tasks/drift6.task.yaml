# Goals upwind (east), past three pillars: every robot works against the drift all the way,
# and must hold its goal against it.
network: drift6
goals:
  r1: {center: [4, 2.5], radius: 0.4}
  r2: {center: [4, 0], radius: 0.4}
  r3: {center: [4, -2.5], radius: 0.4}
  r4: {center: [2.5, -1.5], radius: 0.4}
  r5: {center: [2.5, 0.5], radius: 0.4}
  r6: {center: [2.5, 2.5], radius: 0.4}
obstacles:
  - {center: [0.5, 1.2], radius: 0.5}
  - {center: [0.5, -1.2], radius: 0.5}
  - {center: [1.0, 3.2], radius: 0.4}
separation: 0.4
horizons: 40

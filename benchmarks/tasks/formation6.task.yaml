# The formation moves 7 units to the right, onto its slots around the anchor.
network: formation6
goals:
  r1: {center: [3, -0.5], radius: 0.4}
  r2: {center: [4, -0.5], radius: 0.4}
  r3: {center: [5, -0.5], radius: 0.4}
  r4: {center: [5, 0.5], radius: 0.4}
  r5: {center: [4, 0.5], radius: 0.4}
  r6: {center: [3, 0.5], radius: 0.4}
separation: 0.3
horizons: 20

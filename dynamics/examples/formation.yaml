# Connectivity-maintaining formation of four agents on a directed cycle. The attraction
# k (x_j - x) / (R^2 - |x_j - x|^2) grows without bound as a neighbour approaches the
# communication radius R = 2, which keeps the links alive; initial links have length 1.
name: formation
state: [x, y]
horizon: {T: 0.5, tau: 0.25}
parameters: {k: 0.2, R2: 4}
design: {lambda: 0.5}
coupling:
  pair:
    - "k*(x_j - x)/(R2 - (x_j - x)**2 - (y_j - y)**2)"
    - "k*(y_j - y)/(R2 - (x_j - x)**2 - (y_j - y)**2)"
agents:
  - {name: f1, x0: [0.0, 0.0], v_max: 0.2, neighbors: [f4, f2]}
  - {name: f2, x0: [1.0, 0.0], v_max: 0.2, neighbors: [f1]}
  - {name: f3, x0: [1.0, 1.0], v_max: 0.2, neighbors: [f2]}
  - {name: f4, x0: [0.0, 1.0], v_max: 0.2, neighbors: [f3, f1]}

# Four agents on the corners of a square, to exchange corners around a central obstacle.
# Each is weakly drawn towards the next one on a ring, f_i = 0.02 (x_next - x_i); the task
# example:swap4 asks every agent for the opposite corner, neighbours 0.3 apart.
name: swap4
state: [x, y]
horizon: {T: 1.0, tau: 0.2}
design: {lambda: 0.8}
coupling:
  pair: ["0.02*(x_j - x)", "0.02*(y_j - y)"]
agents:
  - {name: a1, x0: [-3, -3], v_max: 1.0, neighbors: [a2]}
  - {name: a2, x0: [3, -3], v_max: 1.0, neighbors: [a3]}
  - {name: a3, x0: [3, 3], v_max: 1.0, neighbors: [a4]}
  - {name: a4, x0: [-3, 3], v_max: 1.0, neighbors: [a1]}

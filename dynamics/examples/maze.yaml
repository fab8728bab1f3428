# Three agents on a line graph, to cross a walled maze from left to right (task example:maze).
# Each is weakly drawn towards its neighbours, f_i = 0.02 sum_j (x_j - x_i).
name: maze
state: [x, y]
horizon: {T: 1.0, tau: 0.2}
design: {lambda: 0.8}
coupling:
  pair: ["0.02*(x_j - x)", "0.02*(y_j - y)"]
agents:
  - {name: m1, x0: [-3.5, -1], v_max: 1.2, neighbors: [m2]}
  - {name: m2, x0: [-3.5, 0], v_max: 1.2, neighbors: [m1, m3]}
  - {name: m3, x0: [-3.5, 1], v_max: 1.2, neighbors: [m2]}

# Consensus on a directed triangle with a chord; two agents start anywhere in a ball.
name: consensus_x0_radius
state: [x, y]
horizon: {T: 0.5, tau: 0.25}
coupling:
  pair: ["0.3*(x_j - x)", "0.3*(y_j - y)"]
agents:
  - {name: a1, x0: [0, 0], x0_radius: 0.05, v_max: 1, neighbors: [a2, a3]}
  - {name: a2, x0: [1, 0], x0_radius: 0.2, v_max: 1, neighbors: [a3]}
  - {name: a3, x0: [0, 1], v_max: 0.5, neighbors: [a1]}

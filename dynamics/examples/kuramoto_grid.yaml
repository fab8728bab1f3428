# Kuramoto-like coupling on a 3 x 3 grid in the plane: each agent is pulled towards its
# grid neighbours through k*sin of the coordinate differences, with a weak pull to the origin.
name: kuramoto_grid
state: [x, y]
horizon: {T: 0.5, tau: 0.25}
parameters: {k: 0.15, c: 0.05}
design: {lambda: 0.5}
coupling:
  pair: ["k*sin(x_j - x)", "k*sin(y_j - y)"]
  self: ["-c*x", "-c*y"]
agents:
  - {name: g11, x0: [0.0, 0.0], v_max: 1.0, neighbors: [g12, g21]}
  - {name: g12, x0: [1.0, 0.0], v_max: 1.0, neighbors: [g11, g13, g22]}
  - {name: g13, x0: [2.0, 0.0], v_max: 1.0, neighbors: [g12, g23]}
  - {name: g21, x0: [0.0, 1.0], v_max: 1.0, neighbors: [g11, g22, g31]}
  - {name: g22, x0: [1.0, 1.0], v_max: 1.0, neighbors: [g12, g21, g23, g32]}
  - {name: g23, x0: [2.0, 1.0], v_max: 1.0, neighbors: [g13, g22, g33]}
  - {name: g31, x0: [0.0, 2.0], v_max: 1.0, neighbors: [g21, g32]}
  - {name: g32, x0: [1.0, 2.0], v_max: 1.0, neighbors: [g22, g31, g33]}
  - {name: g33, x0: [2.0, 2.0], v_max: 1.0, neighbors: [g23, g32]}

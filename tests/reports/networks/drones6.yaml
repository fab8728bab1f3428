# Six drones in a 3-D formation: each keeps its offset to two neighbours. Drones d1 and d2
# hover at the same (x, y), one above the other (z = +1 and z = -1): an x-y projection alone
# would show them on one spot.
name: drones6
state: [x, y, z]
horizon: {T: 0.5, tau: 0.25}
agents:
  - {name: d1, x0: [0, 0, 1], v_max: 1, neighbors: [d2, d3],
     f: ["0.4*(x_d2 - x) + 0.4*(x_d3 - x - 1)", "0.4*(y_d2 - y) + 0.4*(y_d3 - y)", "0.4*(z_d2 - z + 2) + 0.4*(z_d3 - z + 1)"]}
  - {name: d2, x0: [0, 0, -1], v_max: 1, neighbors: [d1, d4],
     f: ["0.4*(x_d1 - x) + 0.4*(x_d4 - x - 1)", "0.4*(y_d1 - y) + 0.4*(y_d4 - y)", "0.4*(z_d1 - z - 2) + 0.4*(z_d4 - z - 1)"]}
  - {name: d3, x0: [1, 0, 0], v_max: 1.2, neighbors: [d1, d5],
     f: ["0.4*(x_d1 - x + 1) + 0.4*(x_d5 - x)", "0.4*(y_d1 - y) + 0.4*(y_d5 - y - 1)", "0.4*(z_d1 - z - 1) + 0.4*(z_d5 - z)"]}
  - {name: d4, x0: [1, 0, -2], v_max: 1.2, neighbors: [d2, d6],
     f: ["0.4*(x_d2 - x + 1) + 0.4*(x_d6 - x)", "0.4*(y_d2 - y) + 0.4*(y_d6 - y - 1)", "0.4*(z_d2 - z + 1) + 0.4*(z_d6 - z)"]}
  - {name: d5, x0: [1, 1, 0], v_max: 0.8, neighbors: [d3, d6],
     f: ["0.4*(x_d3 - x) + 0.4*(x_d6 - x)", "0.4*(y_d3 - y + 1) + 0.4*(y_d6 - y)", "0.4*(z_d3 - z) + 0.4*(z_d6 - z + 2)"]}
  - {name: d6, x0: [1, 1, -2], v_max: 0.8, neighbors: [d4, d5],
     f: ["0.4*(x_d4 - x) + 0.4*(x_d5 - x)", "0.4*(y_d4 - y + 1) + 0.4*(y_d5 - y)", "0.4*(z_d4 - z) + 0.4*(z_d5 - z - 2)"]}

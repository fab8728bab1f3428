# Linear weighted consensus on 5 agents, at --max-boxes 40.
name: consensus5
state: [x, y]
horizon: {T: 0.5, tau: 0.25}
agents:
  - {name: c1, x0: [0, 0], v_max: 1, neighbors: [c2, c5], f: ["0.3*(x_c2 - x) + 0.2*(x_c5 - x)", "0.3*(y_c2 - y) + 0.2*(y_c5 - y)"]}
  - {name: c2, x0: [1, 0], v_max: 1, neighbors: [c3], f: ["0.4*(x_c3 - x)", "0.4*(y_c3 - y)"]}
  - {name: c3, x0: [1, 1], v_max: 0.5, neighbors: [c4, c1], f: ["0.25*(x_c4 - x) + 0.1*(x_c1 - x)", "0.25*(y_c4 - y) + 0.1*(y_c1 - y)"]}
  - {name: c4, x0: [0, 1], v_max: 1, neighbors: [c5], f: ["0.35*(x_c5 - x)", "0.35*(y_c5 - y)"]}
  - {name: c5, x0: [0.5, 0.5], v_max: 1, neighbors: [c1], f: ["0.2*(x_c1 - x)", "0.2*(y_c1 - y)"]}

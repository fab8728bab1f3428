# A 3-D network with a leader that has no neighbours and per-agent lambda, at --max-boxes 12.
name: leader3d
state: [x, y, z]
horizon: {T: 0.5, tau: 0.2}
coupling:
  pair: ["0.25*tanh(x_j - x)", "0.25*tanh(y_j - y)", "0.25*tanh(z_j - z)"]
  self: ["-0.05*x", "-0.05*y", "-0.05*z"]
agents:
  - {name: lead, x0: [0, 0, 0], v_max: 1, neighbors: [], f: ["0.2", "0.1*cos(y)", "-0.1*z"]}
  - {name: f1, x0: [1, 0, 0], v_max: 1, neighbors: [lead], lambda: 0.4}
  - {name: f2, x0: [0, 1, 0], v_max: 0.8, neighbors: [lead, f1], lambda: 0.6}
  - {name: f3, x0: [0, 0, 1], v_max: 1.2, neighbors: [f2, f1]}

# The same 1-D line of 8 agents at the default budget.
name: line8
state: [x]
horizon: {T: 0.6, tau: 0.25}
agents:
  - {name: b1, x0: [0], v_max: 1, neighbors: [b2], f: ["0.3*sin(x_b2 - x)"]}
  - {name: b2, x0: [0.5], v_max: 1, neighbors: [b1, b3], f: ["0.2*sin(x_b1 - x) + 0.2*tanh(x_b3 - x)/(1 + exp(-(x_b3 - x)))"]}
  - {name: b3, x0: [1], v_max: 1, neighbors: [b2, b4], f: ["0.2*sin(x_b2 - x) + 0.2*tanh(x_b4 - x)/(1 + exp(-(x_b4 - x)))"]}
  - {name: b4, x0: [1.5], v_max: 1, neighbors: [b3, b5], f: ["0.2*sin(x_b3 - x) + 0.2*sin(x_b5 - x)"]}
  - {name: b5, x0: [2], v_max: 1, neighbors: [b4, b6], f: ["0.2*tanh(x_b4 - x)/(1 + exp(-(x_b4 - x))) + 0.2*sin(x_b6 - x)"]}
  - {name: b6, x0: [2.5], v_max: 1, neighbors: [b5, b7], f: ["0.2*sin(x_b5 - x) + 0.2*sin(x_b7 - x)"]}
  - {name: b7, x0: [3], v_max: 1, neighbors: [b6, b8], f: ["0.2*sin(x_b6 - x) + 0.2*tanh(x_b8 - x)/(1 + exp(-(x_b8 - x)))"]}
  - {name: b8, x0: [3.5], v_max: 1, neighbors: [b7], f: ["0.3*sin(x_b7 - x)"]}

# An agent with f = 0 and no neighbours: its reach-step covers are empty, which the checker
# once rejected as incomplete trees (phi = 0 needs no cover).
name: zero_drift
state: [x, y]
horizon: {T: 7/15, tau: 7/75}
coupling:
  pair: ["3/20*tanh(x_j - x)/(1 + exp(-(x_j - x)))", "1/8*tanh(y_j - y)/(1 + exp(-(y_j - y)))"]
agents:
  - {name: a0, x0: [-2, 2], v_max: 2/3, neighbors: [], f: ["-0.1*x", "-0.1*(y)**3"]}
  - {name: a1, x0: [-3/2, 2], v_max: 21/17, neighbors: [a2, a4]}
  - {name: a2, x0: [-5/6, -2], v_max: 17/12, neighbors: [], f: ["-5/17*x/(1 + (x)**2)", "-0.05*abs(y)"]}
  - {name: a4, x0: [1, 1], v_max: 1, neighbors: [], f: ["0", "0"]}

# Two agents whose checker re-evaluation of a reach-step rate once fell 1.7e-9 above the
# stated rate (5.1304297793799192 against a box bound of 5.1304297810858168).
name: square_rate
state: [x]
horizon: {T: 0.5, tau: 0.2}
agents:
  - {name: a, x0: [1], v_max: 1, neighbors: [b], f: ["x**2 + 0.1*x_b**2"]}
  - {name: b, x0: [0.5], v_max: 1, neighbors: [a], f: ["x*x_a"]}

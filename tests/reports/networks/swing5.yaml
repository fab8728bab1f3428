# Five generators, swing-like: theta' = omega, omega' = -d omega + sum k sin(theta_j - theta).
# Angle-like states: the agents' x0 all sit near one line, and one agent (g5) has a reach ball
# much larger than the others' (its damping is weak and its input bound large).
name: swing5
state: [theta, omega]
horizon: {T: 1.0, tau: 0.25}
coupling:
  self: ["omega", "-0.5*omega"]
  pair: ["0", "0.8*sin(theta_j - theta)"]
agents:
  - {name: g1, x0: [0.0, 0.0], v_max: 0.5, neighbors: [g2, g5]}
  - {name: g2, x0: [0.1, 0.0], v_max: 0.5, neighbors: [g1, g3]}
  - {name: g3, x0: [0.2, 0.1], v_max: 0.5, neighbors: [g2, g4]}
  - {name: g4, x0: [0.3, 0.0], v_max: 0.5, neighbors: [g3, g5]}
  - {name: g5, x0: [0.4, -0.1], v_max: 6.0, neighbors: [g4, g1],
     f: ["omega", "-0.05*omega + 0.8*sin(theta_g4 - theta) + 0.8*sin(theta_g1 - theta)"]}

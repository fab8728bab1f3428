# A connectivity-maintaining potential with a pole at the communication radius, at
# --max-boxes 4 (every run of such specs once failed its check at budgets 4, 12, 40).
name: potential
state: [x, y]
horizon: {T: 0.4, tau: 0.2}
parameters: {k: 0.15, R2: 6.25}
coupling:
  pair:
    - "k*(x_j - x)/(R2 - (x_j - x)**2 - (y_j - y)**2)"
    - "k*(y_j - y)/(R2 - (x_j - x)**2 - (y_j - y)**2)"
agents:
  - {name: p1, x0: [0, 0], v_max: 0.3, neighbors: [p2, p3]}
  - {name: p2, x0: [1.2, 0], v_max: 0.3, neighbors: [p3]}
  - {name: p3, x0: [0.6, 1], v_max: 0.3, neighbors: [p1]}

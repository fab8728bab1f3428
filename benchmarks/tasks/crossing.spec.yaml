# Three robots in the plane with a distance-dependent attraction to one neighbour each,
# k (x_j - x) / (1 + |x_j - x|^2), whose paths cross between two round obstacles.
name: crossing
state: [x, y]
horizon: {T: 1.0, tau: 0.2}
design: {lambda: 0.7}
parameters: {k: 0.05}
coupling:
  pair:
    - "k*(x_j - x)/(1 + (x_j - x)**2 + (y_j - y)**2)"
    - "k*(y_j - y)/(1 + (x_j - x)**2 + (y_j - y)**2)"
agents:
  - {name: r1, x0: [-3, 0], v_max: 1.0, neighbors: [r2]}
  - {name: r2, x0: [0, -3], v_max: 0.8, neighbors: [r3]}
  - {name: r3, x0: [2.5, 2.5], v_max: 1.2, neighbors: [r1]}

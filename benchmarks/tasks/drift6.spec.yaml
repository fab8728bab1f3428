# Six robots on a ring in a steady drift of 0.25 to the west (a current, or wind), 25% of the
# weakest robot's v_max; each is weakly drawn to the next one on the ring.
name: drift6
state: [x, y]
horizon: {T: 1.0, tau: 0.2}
design: {lambda: 0.7}
parameters: {w: 0.25, k: 0.02}
coupling:
  self: ["-w", "0"]
  pair: ["k*(x_j - x)", "k*(y_j - y)"]
agents:
  - {name: r1, x0: [-4, 2], v_max: 1.0, neighbors: [r2]}
  - {name: r2, x0: [-4, 0], v_max: 1.1, neighbors: [r3]}
  - {name: r3, x0: [-4, -2], v_max: 1.2, neighbors: [r4]}
  - {name: r4, x0: [-2, -2], v_max: 1.0, neighbors: [r5]}
  - {name: r5, x0: [-2, 0], v_max: 1.1, neighbors: [r6]}
  - {name: r6, x0: [-2, 2], v_max: 1.2, neighbors: [r1]}

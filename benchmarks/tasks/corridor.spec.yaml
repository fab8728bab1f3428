# Two robots at the ends of a corridor one robot wide, to exchange places; the corridor has
# one passing bay halfway. They are weakly drawn to each other.
name: corridor
state: [x, y]
horizon: {T: 1.0, tau: 0.2}
design: {lambda: 0.7}
parameters: {k: 0.01}
coupling:
  pair: ["k*(x_j - x)", "k*(y_j - y)"]
agents:
  - {name: east, x0: [-4.5, 0], v_max: 1.0, neighbors: [west]}
  - {name: west, x0: [4.5, 0], v_max: 1.0, neighbors: [east]}

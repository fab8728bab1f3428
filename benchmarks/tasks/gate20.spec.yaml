# Twenty robots in a 4 x 5 block, to cross a wall through a gate narrower than two of them
# (0.9 wide, separation 0.5); each is weakly drawn to the next one in the block.
name: gate20
state: [x, y]
horizon: {T: 1.0, tau: 0.2}
design: {lambda: 0.7}
parameters: {k: 0.01}
coupling:
  pair: ["k*(x_j - x)", "k*(y_j - y)"]
agents:
  - {name: g00, x0: [-5, -1.8], v_max: 1, neighbors: [g01]}
  - {name: g01, x0: [-5, -0.9], v_max: 1.1, neighbors: [g02]}
  - {name: g02, x0: [-5, 0], v_max: 1.2, neighbors: [g03]}
  - {name: g03, x0: [-5, 0.9], v_max: 1, neighbors: [g04]}
  - {name: g04, x0: [-5, 1.8], v_max: 1.1, neighbors: [g05]}
  - {name: g05, x0: [-4.1, -1.8], v_max: 1.2, neighbors: [g06]}
  - {name: g06, x0: [-4.1, -0.9], v_max: 1, neighbors: [g07]}
  - {name: g07, x0: [-4.1, 0], v_max: 1.1, neighbors: [g08]}
  - {name: g08, x0: [-4.1, 0.9], v_max: 1.2, neighbors: [g09]}
  - {name: g09, x0: [-4.1, 1.8], v_max: 1, neighbors: [g10]}
  - {name: g10, x0: [-3.2, -1.8], v_max: 1.1, neighbors: [g11]}
  - {name: g11, x0: [-3.2, -0.9], v_max: 1.2, neighbors: [g12]}
  - {name: g12, x0: [-3.2, 0], v_max: 1, neighbors: [g13]}
  - {name: g13, x0: [-3.2, 0.9], v_max: 1.1, neighbors: [g14]}
  - {name: g14, x0: [-3.2, 1.8], v_max: 1.2, neighbors: [g15]}
  - {name: g15, x0: [-2.3, -1.8], v_max: 1, neighbors: [g16]}
  - {name: g16, x0: [-2.3, -0.9], v_max: 1.1, neighbors: [g17]}
  - {name: g17, x0: [-2.3, 0], v_max: 1.2, neighbors: [g18]}
  - {name: g18, x0: [-2.3, 0.9], v_max: 1, neighbors: [g19]}
  - {name: g19, x0: [-2.3, 1.8], v_max: 1.1, neighbors: [g00]}

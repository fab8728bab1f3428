# Four drones in 3-D, each pulled towards the next on a ring through k sin of the coordinate
# differences, fly through a square hole in a wall.
name: gap3d
state: [x, y, z]
horizon: {T: 1.0, tau: 0.2}
design: {lambda: 0.8}
parameters: {k: 0.03}
agents:
  - name: d1
    x0: [-3, 0.6, 0.6]
    v_max: 1.0
    neighbors: [d2]
    f: ["k*sin(x_d2 - x)", "k*sin(y_d2 - y)", "k*sin(z_d2 - z)"]
  - name: d2
    x0: [-3, -0.6, 0.6]
    v_max: 1.0
    neighbors: [d3]
    f: ["k*sin(x_d3 - x)", "k*sin(y_d3 - y)", "k*sin(z_d3 - z)"]
  - name: d3
    x0: [-3, -0.6, -0.6]
    v_max: 1.1
    neighbors: [d4]
    f: ["k*sin(x_d4 - x)", "k*sin(y_d4 - y)", "k*sin(z_d4 - z)"]
  - name: d4
    x0: [-3, 0.6, -0.6]
    v_max: 0.9
    neighbors: [d1]
    f: ["k*sin(x_d1 - x)", "k*sin(y_d1 - y)", "k*sin(z_d1 - z)"]

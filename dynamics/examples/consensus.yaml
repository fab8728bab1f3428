# Linear weighted consensus on a directed ring of six agents with two chords.
# f_i = sum_j a_ij (x_j - x_i): the constants are known in closed form,
# L_1(i) = sqrt(sum_j a_ij^2) and L_2(i) = sum_j a_ij, which makes this the reference case.
name: consensus
state: [x, y]
horizon: {T: 0.5, tau: 0.25}
design: {lambda: 0.5}
agents:
  - name: a1
    x0: [1.0, 0.0]
    v_max: 1.0
    neighbors: [a6, a4]
    f: ["0.3*(x_a6 - x) + 0.1*(x_a4 - x)", "0.3*(y_a6 - y) + 0.1*(y_a4 - y)"]
  - name: a2
    x0: [0.5, 0.866]
    v_max: 1.0
    neighbors: [a1]
    f: ["0.4*(x_a1 - x)", "0.4*(y_a1 - y)"]
  - name: a3
    x0: [-0.5, 0.866]
    v_max: 0.8
    neighbors: [a2]
    f: ["0.25*(x_a2 - x)", "0.25*(y_a2 - y)"]
  - name: a4
    x0: [-1.0, 0.0]
    v_max: 1.0
    neighbors: [a3, a1]
    f: ["0.3*(x_a3 - x) + 0.15*(x_a1 - x)", "0.3*(y_a3 - y) + 0.15*(y_a1 - y)"]
  - name: a5
    x0: [-0.5, -0.866]
    v_max: 1.2
    neighbors: [a4]
    f: ["0.35*(x_a4 - x)", "0.35*(y_a4 - y)"]
  - name: a6
    x0: [0.5, -0.866]
    v_max: 1.0
    neighbors: [a5]
    f: ["0.3*(x_a5 - x)", "0.3*(y_a5 - y)"]
    lambda: 0.4

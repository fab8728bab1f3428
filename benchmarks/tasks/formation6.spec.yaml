# Six robots in a 2 x 3 formation, written the way a user writes one: each reads its two
# neighbours along the formation's perimeter with gain 0.3 on the offset from its slot, and
# is pulled with gain 0.05 towards its slot around an anchor at (3, -0.5). All f are affine.
name: formation6
state: [x, y]
horizon: {T: 1, tau: 0.25}
design: {lambda: 0.5}
agents:
  - name: r1
    x0: [-4, -0.5]
    v_max: 0.6
    neighbors: [r6, r2]
    f: ["0.3*(x_r6 - x - 0) + 0.3*(x_r2 - x - 1) + 0.05*(3 - x)", "0.3*(y_r6 - y - 1) + 0.3*(y_r2 - y - 0) + 0.05*(-0.5 - y)"]
  - name: r2
    x0: [-3, -0.5]
    v_max: 0.8
    neighbors: [r1, r3]
    f: ["0.3*(x_r1 - x + 1) + 0.3*(x_r3 - x - 1) + 0.05*(4 - x)", "0.3*(y_r1 - y - 0) + 0.3*(y_r3 - y - 0) + 0.05*(-0.5 - y)"]
  - name: r3
    x0: [-2, -0.5]
    v_max: 1.0
    neighbors: [r2, r4]
    f: ["0.3*(x_r2 - x + 1) + 0.3*(x_r4 - x - 0) + 0.05*(5 - x)", "0.3*(y_r2 - y - 0) + 0.3*(y_r4 - y - 1) + 0.05*(-0.5 - y)"]
  - name: r4
    x0: [-2, 0.5]
    v_max: 1.2
    neighbors: [r3, r5]
    f: ["0.3*(x_r3 - x - 0) + 0.3*(x_r5 - x + 1) + 0.05*(5 - x)", "0.3*(y_r3 - y + 1) + 0.3*(y_r5 - y - 0) + 0.05*(0.5 - y)"]
  - name: r5
    x0: [-3, 0.5]
    v_max: 0.9
    neighbors: [r4, r6]
    f: ["0.3*(x_r4 - x - 1) + 0.3*(x_r6 - x + 1) + 0.05*(4 - x)", "0.3*(y_r4 - y - 0) + 0.3*(y_r6 - y - 0) + 0.05*(0.5 - y)"]
  - name: r6
    x0: [-4, 0.5]
    v_max: 0.7
    neighbors: [r5, r1]
    f: ["0.3*(x_r5 - x - 1) + 0.3*(x_r1 - x - 0) + 0.05*(3 - x)", "0.3*(y_r5 - y - 0) + 0.3*(y_r1 - y + 1) + 0.05*(0.5 - y)"]

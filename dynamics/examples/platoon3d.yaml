# Heterogeneous leader-follower platoon in 3-D. The leader has no neighbours and cruises
# along x; each follower tracks the agent ahead at a gap of 1 along x with its own gain and
# input bound, and the last one also watches the leader.
name: platoon3d
state: [x, y, z]
horizon: {T: 0.5, tau: 0.25}
parameters: {gap: 1}
design: {lambda: 0.5}
agents:
  - name: leader
    x0: [3.0, 0.0, 1.0]
    v_max: 0.5
    neighbors: []
    f: ["0.5", "0", "-0.1*(z - 1)"]
  - name: p1
    x0: [2.0, 0.2, 1.0]
    v_max: 0.8
    neighbors: [leader]
    f: ["0.4*(x_leader - x - gap)", "0.4*(y_leader - y)", "0.4*(z_leader - z)"]
  - name: p2
    x0: [1.0, -0.1, 1.1]
    v_max: 1.0
    neighbors: [p1]
    f: ["0.3*(x_p1 - x - gap)", "0.3*(y_p1 - y)", "0.3*(z_p1 - z)"]
  - name: p3
    x0: [0.0, 0.0, 0.9]
    v_max: 1.2
    neighbors: [p2, leader]
    f:
      - "0.3*(x_p2 - x - gap) + 0.05*(x_leader - x - 3*gap)"
      - "0.3*(y_p2 - y) + 0.05*(y_leader - y)"
      - "0.3*(z_p2 - z) + 0.05*(z_leader - z)"
    lambda: 0.4

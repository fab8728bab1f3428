# sinh/cosh gradients over wide boxes at a 12-box budget overflowed binary64 in a splitting
# heuristic, and numpy's RuntimeWarning escaped (found by the slow chain profile).
name: chain
state: [x]
horizon: {T: 11/15, tau: 44/135}
parameters: {k: 791/11010}
design: {lambda: 0.25}
coupling:
  pair: [-(-x + x_j)**3/(2*(-x + x_j)**4 + 6)]
  self: [-abs(x)/20]
  domain: [(-x + x_j)**4 + 3 != 0]
agents:
- name: a0
  x0: [-2]
  v_max: 1.2
  neighbors: [a5, a3, a4]
  f: [-3*sin(x_a5)/31 - 4*cos(x_a4)/29 - 11*tanh(x - x_a3)/(23*exp(x - x_a3) + 23)]
  domain: [exp(x - x_a3) + 1 != 0]
- name: a1
  x0: [5/7]
  v_max: 0.9
  neighbors: []
- name: a2
  x0: [0]
  v_max: 4/3
  neighbors: [a3]
- name: a3
  x0: [7/6]
  v_max: 1.25
  neighbors: [a0, a5, a2]
  f: [5*abs(x)/13 - 2*atan(x_a2)/17 + 9*sinh(x_a0)/(40*cosh(x_a0) + 80)]
  domain: [cosh(x_a0) + 2 != 0]
  lambda: 4/7
- name: a4
  x0: [5/3]
  v_max: 1.35
  neighbors: [a2, a3]
  f: [-9*atan(x)/40 + 2*sinh(x - x_a2)/(5*cosh(x - x_a2) + 10)]
  domain: [cosh(x - x_a2) + 2 != 0]
  lambda: 1/6
- name: a5
  x0: [0]
  v_max: 10/7
  neighbors: []
  f: [6*x*cos(x)/37]


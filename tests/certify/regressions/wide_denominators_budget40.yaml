# Denominators 2 + cosh(d), 1 + exp(-d) and 1 + d^2 on wide boxes: in ball arithmetic
# their products and powers once appeared to contain 0, so the checker could not enclose
# L_1 on any box (now end-point products and powers).
name: wide_denominators
state: [x, y]
horizon: {T: 7/16, tau: 7/40}
parameters: {k: 46/275}
agents:
  - {name: a0, x0: [-9/5, -1], v_max: 7/20, neighbors: [a3], f: ["2/7*exp(-(x_a3 - x)**2)", "-5/29*tanh(y_a3)"]}
  - {name: a1, x0: [1, 2], v_max: 30/19, neighbors: [a5], f: ["-0.05*abs(x) + -17/40*cos(x_a5)", "1/17*sqrt(1 + (y_a5)**2)"]}
  - {name: a3, x0: [3/4, -2], v_max: 1/10, neighbors: [a0, a1, a5], f: ["-0.1*x + 11/27*sinh(x_a0 - x)/(2 + cosh(x_a0 - x)) + -8/27*tanh(x_a1 - x)/(1 + exp(-(x_a1 - x)))", "-13/40*k*(y_a0 - y) + -3/34*y_a1 - y/(1 + (y_a1 - y)**2) + 11/31*sin(y_a5 - y)*tanh(y_a5 - y)"], lambda: 7/8}
  - {name: a5, x0: [-1, 2], v_max: 1/3, neighbors: [a1, a3], f: ["-0.1*x + 19/39*sin(x_a1 - x) + -6/13*atan(x_a3 - x)", "-4/19*sin(y_a1 - y)*tanh(y_a1 - y) + -6/17*tanh(y_a3 - y)/(1 + exp(-(y_a3 - y)))"], lambda: 3/5}

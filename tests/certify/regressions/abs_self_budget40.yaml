# A self term -0.05*abs(x) was refused ("DiracDelta(x)"): |x| is Lipschitz and bounded, and
# the forms that need no second derivative bound it. Run with --max-boxes 40, where the
# reach rate once kept a coarse value while the refined cover was stored.
name: abs_self
state: [x, y]
horizon: {T: 0.5, tau: 0.2}
agents:
  - {name: g0, x0: [0, 0], v_max: 1, neighbors: [g1], f: ["-0.05*abs(x) + 0.3*sin(x_g1 - x)", "-0.05*abs(y) + 0.2*tanh(y_g1 - y)"]}
  - {name: g1, x0: [1, 0.5], v_max: 1, neighbors: [g0], f: ["0.2*(x_g0 - x)", "0.1*abs(y_g0 - y)"]}

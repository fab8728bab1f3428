# dt's upper limit is exactly 2 for a0 ((1 - lambda) / (lambda L2) with L2 = 1/2): the stated
# bound 2.0 equals it, which the checker once rejected (its arb ball around 2 is not >= 2).
name: domain
state: [x]
horizon: {T: 1/10, tau: 1/20}
agents:
  - {name: a0, x0: [-1], v_max: 1/2, neighbors: [], f: ["-x + 1/2*sqrt(x - (-3/2))**2"]}
  - {name: a1, x0: [-1], v_max: 1/10, neighbors: [], f: ["-x + 1/10*(x - (-3/2))**(-1/2)"]}

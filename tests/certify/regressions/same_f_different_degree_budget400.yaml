# Two explicit agents with the same f of their own state but different numbers of
# neighbours were grouped into one local problem (an IndexError in the bounds).
name: degrees
state: [x]
horizon: {T: 1/2, tau: 1/20}
agents:
  - {name: a0, x0: [1], v_max: 1/2, neighbors: [], f: ["-x + 1/2*log(x + 2)"]}
  - {name: a1, x0: [1], v_max: 1, neighbors: [a0], f: ["-x + 1/2*log(x + 2)"]}

# The block crosses to the far side of the wall, one robot at a time through the gate, to
# goals 1.6 apart (room to pass between robots that have arrived).
network: gate20
goals:
  g00: {center: [2, -3.2], radius: 0.3}
  g01: {center: [2, -1.6], radius: 0.3}
  g02: {center: [2, 0], radius: 0.3}
  g03: {center: [2, 1.6], radius: 0.3}
  g04: {center: [2, 3.2], radius: 0.3}
  g05: {center: [3.6, -3.2], radius: 0.3}
  g06: {center: [3.6, -1.6], radius: 0.3}
  g07: {center: [3.6, 0], radius: 0.3}
  g08: {center: [3.6, 1.6], radius: 0.3}
  g09: {center: [3.6, 3.2], radius: 0.3}
  g10: {center: [5.2, -3.2], radius: 0.3}
  g11: {center: [5.2, -1.6], radius: 0.3}
  g12: {center: [5.2, 0], radius: 0.3}
  g13: {center: [5.2, 1.6], radius: 0.3}
  g14: {center: [5.2, 3.2], radius: 0.3}
  g15: {center: [6.8, -3.2], radius: 0.3}
  g16: {center: [6.8, -1.6], radius: 0.3}
  g17: {center: [6.8, 0], radius: 0.3}
  g18: {center: [6.8, 1.6], radius: 0.3}
  g19: {center: [6.8, 3.2], radius: 0.3}
obstacles:
  - {lo: [-0.2, -12], hi: [0.2, -0.45]}
  - {lo: [-0.2, 0.45], hi: [0.2, 12]}
separation: 0.5
horizons: 60

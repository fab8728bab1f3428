# The corridor is 1.0 wide (y in [-0.5, 0.5]) and 10 long; the bay widens it to y = 1.7 for
# x in [-0.7, 0.7]. With a separation of 0.6 the robots cannot pass each other in the
# corridor: one must wait in the bay.
network: corridor
goals:
  east: {center: [4.5, 0], radius: 0.3}
  west: {center: [-4.5, 0], radius: 0.3}
obstacles:
  - {lo: [-6, -2], hi: [6, -0.5]}
  - {lo: [-6, 0.5], hi: [-0.7, 2]}
  - {lo: [0.7, 0.5], hi: [6, 2]}
  - {lo: [-6, 1.7], hi: [6, 2.5]}
  - {lo: [-6.5, -2], hi: [-5.2, 2.5]}
  - {lo: [5.2, -2], hi: [6.5, 2.5]}
separation: 0.6
horizons: 60

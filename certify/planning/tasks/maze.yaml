# Three agents cross a maze of two walls (openings at the top, then at the bottom) inside a
# closed box, keeping 0.3 from their neighbours.
network: maze
goals:
  m1: {lo: [3.1, -1.4], hi: [3.9, -0.6]}
  m2: {lo: [3.1, -0.4], hi: [3.9, 0.4]}
  m3: {lo: [3.1, 0.6], hi: [3.9, 1.4]}
obstacles:
  - {lo: [-1.5, -3], hi: [-1.1, 1.2]}
  - {lo: [1.1, -1.2], hi: [1.5, 3]}
  - {lo: [-4.5, 3], hi: [4.5, 3.4]}
  - {lo: [-4.5, -3.4], hi: [4.5, -3]}
  - {lo: [-4.5, -3.4], hi: [-4.1, 3.4]}
  - {lo: [4.1, -3.4], hi: [4.5, 3.4]}
separation: 0.3
horizons: 40

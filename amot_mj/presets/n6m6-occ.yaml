# n6m6 with static occluders (beyond the paper): the n4m5-occ layout plus two walls running
# east-west and two more pillars near the corners.
name: n6m6-occ
n_cameras: 6
n_targets: 6
mounts: null
occluders:
  - {kind: box, x: 50.0, y: 50.0, hx: 7.0, hy: 7.0, height: 12.0}     # central block
  - {kind: box, x: 25.0, y: 62.0, hx: 1.5, hy: 12.0, height: 10.0}    # west wall (north-south)
  - {kind: box, x: 75.0, y: 38.0, hx: 1.5, hy: 12.0, height: 10.0}    # east wall (north-south)
  - {kind: box, x: 40.0, y: 82.0, hx: 10.0, hy: 1.5, height: 8.0}     # north wall (east-west)
  - {kind: box, x: 60.0, y: 18.0, hx: 10.0, hy: 1.5, height: 8.0}     # south wall (east-west)
  - {kind: pillar, x: 36.0, y: 24.0, radius: 2.5, height: 16.0}
  - {kind: pillar, x: 64.0, y: 76.0, radius: 2.5, height: 16.0}
  - {kind: pillar, x: 18.0, y: 18.0, radius: 2.0, height: 14.0}
  - {kind: pillar, x: 82.0, y: 82.0, radius: 2.0, height: 14.0}

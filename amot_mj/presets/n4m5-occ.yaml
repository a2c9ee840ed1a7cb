# n4m5 with static occluders (beyond the paper): a central block, two walls and two pillars.
# Heights are a fifth to a third of the cameras' 50 m, so each hides a band of the floor behind
# it from the cameras on the far side while the others still see it: covering a target then
# needs cameras chosen for their line of sight, not only their angle.
name: n4m5-occ
n_cameras: 4
n_targets: 5
mounts: null
occluders:
  - {kind: box, x: 50.0, y: 50.0, hx: 7.0, hy: 7.0, height: 12.0}     # central block
  - {kind: box, x: 25.0, y: 62.0, hx: 1.5, hy: 12.0, height: 10.0}    # west wall (north-south)
  - {kind: box, x: 75.0, y: 38.0, hx: 1.5, hy: 12.0, height: 10.0}    # east wall (north-south)
  - {kind: pillar, x: 36.0, y: 24.0, radius: 2.5, height: 16.0}
  - {kind: pillar, x: 64.0, y: 76.0, radius: 2.5, height: 16.0}

# Table I setting: 4 cameras, 6 targets; every other field is its default (docs/design.md).
name: n4m6
n_cameras: 4
n_targets: 6
mounts: null   # perimeter rule: mount i at arc length (i + 0.5) * 400 / n from (0, 0)

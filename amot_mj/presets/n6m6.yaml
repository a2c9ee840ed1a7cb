# Table I setting: 6 cameras, 6 targets; every other field is its default (docs/design.md).
name: n6m6
n_cameras: 6
n_targets: 6
mounts: null   # perimeter rule: mount i at arc length (i + 0.5) * 400 / n from (0, 0)

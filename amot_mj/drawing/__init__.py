"""Drawing an arena offscreen: the EGL / OSMesa renderer (`amot_mj.drawing.offscreen`) and the
tiled camera frames with the coverage drawn in (`amot_mj.drawing.frames`), below the environments
whose ``render()`` uses them; recording, replay and video live above, in `amot_mj.render`."""

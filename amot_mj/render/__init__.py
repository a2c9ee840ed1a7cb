"""Headless rendering: offscreen renderers, tiled frames, MP4, recordings and replay."""

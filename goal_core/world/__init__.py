"""Procedural indoor worlds: houses, maps, rendering, agent motion and datasets."""

"""Visualization: the meshcat scene, HTML export, the loopback server, plots."""

"""Dry-friction oscillator with a moving base (Andreaus & Casini, J. Sound Vib. 2001).

Layers, each importing only those before it (tests/test_layers.py): `dynamics`; `analysis`,
`realism`, `presets`, `wire` (CDR, MCAP records, the topic table); `logs`; `scenario`;
`identification`, `plotting`; `ros` (the only rclpy users); `testing`; the entry points.
"""
__version__ = '0.1.0'

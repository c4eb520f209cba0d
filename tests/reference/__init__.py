"""Independent ground truth for subsurface-scattering profiles.

``montecarlo`` is an MCML-style random walk (Wang, Jacques & Zheng 1995) for a pencil beam on a
semi-infinite medium with a smooth dielectric boundary.  It deliberately shares no code with
``profiles`` (the diffusion models it is meant to check).
"""

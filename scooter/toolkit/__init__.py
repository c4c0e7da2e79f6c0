"""Layer 0, the toolkit: multibody dynamics that knows no vehicle (book chapters 2 to 5).

Rigid-body kinematics, the Newton-Euler equations, constraints, wheel
contact, the multibody system that derives a model once, and the plumbing
every layer shares (the disk cache, atomic writes, one-line errors). Nothing
here imports a layer above; a vehicle reaches the toolkit only as data
(:class:`scooter.toolkit.system.ModelData`).
"""

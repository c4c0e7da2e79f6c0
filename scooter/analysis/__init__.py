"""Layer 3, simulation and analysis: what the book does with a model.

Time simulation (chapter 8), linear stability versus speed (chapter 9, the
sub-package :mod:`scooter.analysis.stability`), parameter sweeps (section 9.6)
and steer-torque control (chapter 11). Figures and the command line live one
layer up, in :mod:`scooter.faces`.
"""

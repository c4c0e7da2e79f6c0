"""Layer 4, the faces: how people reach the package.

Plots, animations, the notebook widget, benchmarks, the book's helpers and the
command line ``python -m scooter`` (:mod:`scooter.faces.cli`). Nothing below
imports a face.
"""

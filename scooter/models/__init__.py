"""Layer 1, the models: the scooter, the benchmark bicycle and the rolling disc.

Each model is built from the toolkit (book chapters 4, 6 and 9) together with
its parameters, its starting states (chapter 7) and the scooter's scenarios
(chapter 8); :mod:`scooter.models.catalog` names them all.
"""

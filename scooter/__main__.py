"""``python -m scooter``: see :mod:`scooter.faces.cli`."""
import sys

from .faces.cli import main

sys.exit(main())

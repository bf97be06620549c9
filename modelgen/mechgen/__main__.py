"""`python -m mechgen generate MODEL.py --out generated`."""

import sys

from .cli import main

sys.exit(main())

"""`python -m nsa_cosim_ray campaign|verify ... --shards N [--address ADDR]`."""

import sys

from .driver import main

sys.exit(main())

"""knotfield's front end: the viser app and the ``knotfield`` command line.

A thin layer over :mod:`robots` and :mod:`field`; nothing below imports it.
"""

import os

# The app runs a recompute worker, a motion ticker and viser's threads on few
# cores. numba's OpenMP workers spin after every parallel kernel by default,
# starving those threads (30 -> 40 ticks/s and 35 -> 16 ms per recompute on 2
# cores): let them sleep instead. Only effective before the first parallel call.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

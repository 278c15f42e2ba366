"""nfloc: near-field wideband localisation with TTD + phase-shifter terahertz arrays.

The nfloc library (Rust) called from Python on numpy arrays: position error bounds,
maximum-likelihood localisation by alternating projection (Algorithm 1), Monte Carlo runs,
analog designs and the paper's figures (``figure``: the tidy table as a dict of arrays). Every
number equals the ``nfloc`` CLI's output on the same inputs.

Units are SI throughout: metres (``_m``), radians (``_rad``), seconds (``_s``), hertz
(``_hz``), decibels (``_db``). Bad input raises ``ValueError`` with the CLI's message; a
failure while computing (a singular Fisher information, linearly dependent users) raises
``RuntimeError``. The long calls release the GIL; ``locate`` and ``figure`` can be interrupted
with Ctrl-C.

>>> import nfloc
>>> sc = nfloc.Scenario.table_i()
>>> a = nfloc.Analog.preset("ps-focus", sc)
>>> round(nfloc.crb(sc, a, "known-pilot", snr_db=10).peb_m, 6)
0.000195
"""

from ._nfloc import (
    Analog,
    CrbResult,
    EstimateResult,
    LocateResult,
    Scenario,
    __version__,
    crb,
    design,
    estimate,
    figure,
    locate,
    peb_map,
    synthesize,
)

__all__ = [
    "Analog",
    "CrbResult",
    "EstimateResult",
    "LocateResult",
    "Scenario",
    "__version__",
    "crb",
    "design",
    "estimate",
    "figure",
    "locate",
    "peb_map",
    "synthesize",
]

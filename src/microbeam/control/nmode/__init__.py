"""The controlled Lagrangian for the N-mode model of eq. (4) (docs/nmode.md).

* :mod:`~microbeam.control.nmode.gainset` - :class:`~microbeam.control.nmode.gainset.NModeGains`;
* :mod:`~microbeam.control.nmode.law` - the N-mode law (eqs. 5–20 for N modes);
* :mod:`~microbeam.control.nmode.conditions` - its certificate (eqs. 16, 21–26 for N modes);
* :mod:`~microbeam.control.nmode.compare` - designs compared on an N-mode plant.
"""

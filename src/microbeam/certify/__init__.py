"""Rigorous robust-stability certificates of the linearised loop over a box (docs/theory/proof.md).

* :mod:`~microbeam.certify.dual` - balls with their centre value and gradient (mean-value form);
* :mod:`~microbeam.certify.polynomials` - characteristic polynomial, Routh column, bilinear map;
* :mod:`~microbeam.certify.loop` - the closed loop over a box of devices, by the package's one
  assembly run on balls;
* :mod:`~microbeam.certify.search` - branch and bound: proved, counterexample or undecided;
* :mod:`~microbeam.certify.attraction` - a proved region of attraction of the saturated nonlinear
  one-mode loop (a sublevel set of the shaped energy).
"""

from microbeam.certify.attraction import AttractionEstimate, region_of_attraction
from microbeam.certify.search import VERDICTS, Certificate, SubBox, certify

__all__ = ["VERDICTS", "AttractionEstimate", "Certificate", "SubBox", "certify", "region_of_attraction"]

"""Sweep specifications: a TOML file describing many closed-loop trajectories.

* :mod:`~microbeam.sweep.spec.reader` - the file format and :func:`load_spec`;
* :mod:`~microbeam.sweep.spec.schema` - :class:`SweepSpec` and its canonical form;
* :mod:`~microbeam.sweep.spec.base` - the scenario part (``[model]``, nominal device, ``scenario``);
* :mod:`~microbeam.sweep.spec.dimension` - one dimension;
* :mod:`~microbeam.sweep.spec.parse` - TOML to a spec; :mod:`~microbeam.sweep.spec.values` - value checks.
"""

from microbeam.sweep.spec import reader
from microbeam.sweep.spec.reader import *  # noqa: F403 - the package's public names are the reader's

__all__ = list(reader.__all__)

"""``microbeam study``: a device, its uncertainty and its hardware in; a design one could build out.

:mod:`~microbeam.study.spec` reads and validates the study file, :mod:`~microbeam.study.run` runs
the resumable chain of stages, :mod:`~microbeam.study.designs` builds and measures every design on
the same truth plant and hardware, :mod:`~microbeam.study.summary` writes ``study.json``, the
figures and ``report.html`` (docs/study.md).
"""

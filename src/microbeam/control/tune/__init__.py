"""Gain synthesis with a robustness certificate over an uncertainty set (docs/tuning.md).

* :mod:`~microbeam.control.tune.uncertainty` - boxes of relative parameter changes;
* :mod:`~microbeam.control.tune.space` - the gain boxes searched;
* :mod:`~microbeam.control.tune.objective`, :mod:`~microbeam.control.tune.scores` - what is optimised;
* :mod:`~microbeam.control.tune.search` - :func:`tune`, the entry point;
* :mod:`~microbeam.control.tune.set_certificate` - the certificate over the set;
* :mod:`~microbeam.control.tune.proof` - the rigorous proof of the final design (microbeam.certify);
* :mod:`~microbeam.control.tune.confirmation` - nonlinear confirmation of the worst point;
* :mod:`~microbeam.control.tune.front` - the Pareto front; :mod:`~microbeam.control.tune.result` the result.

``from microbeam.control.tune import tune`` is the entry point; it is served on first use, so that
``import microbeam.control`` does not pay for the simulation stack.
"""

__all__ = ["tune"]


def __getattr__(name: str):
    """Serve :func:`tune` on first use (PEP 562)."""
    if name == "tune":
        from microbeam.control.tune.search import tune

        globals()["tune"] = tune
        return tune
    raise AttributeError(f"module 'microbeam.control.tune' has no attribute {name!r}")

"""Section 5 of the paper: the one-command reproduction of Figures 2–4 and its claims.

* :mod:`~microbeam.paper.reproduce` - :func:`~microbeam.paper.reproduce.run_reproduction` and its files;
* :mod:`~microbeam.paper.claims` - each claim with the quantity that tests it;
* :mod:`~microbeam.paper.measures` - the measures of a response the claims rest on.
"""

"""Robustness commands of the ``microbeam`` CLI (robustness, montecarlo, spillover)."""

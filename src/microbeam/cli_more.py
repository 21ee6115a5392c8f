"""Simulation and analysis commands of the ``microbeam`` CLI (registered on :data:`microbeam.cli.app`)."""

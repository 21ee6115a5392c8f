"""The ``microbeam sweep`` command (batched sweeps into a resumable Zarr store)."""

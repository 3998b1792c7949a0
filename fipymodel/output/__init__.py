"""Results: Datasets, sweeps and their storage, the paper's criteria, plots."""

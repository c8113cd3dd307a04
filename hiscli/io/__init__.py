"""Input/output: rig recordings (HDF5, specs/recording-format.md) and processed-data CSVs."""

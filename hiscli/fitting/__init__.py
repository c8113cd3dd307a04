"""Fitting: bounded parameters and reports (params), Theory 1 and calibration (modal), Theory 2 (forced)."""

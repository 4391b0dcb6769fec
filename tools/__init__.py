"""The bench around the ECU and the plant: sandbox, LUT generation, runs, reports (``abs_bench``)."""

"""The bench around the ECU and the plant: sandbox, LUT generation, runs and reports."""

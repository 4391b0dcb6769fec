"""The braking quarter-car of Agwah & Eze, as a deterministic simulation (installed as ``abs_plant``)."""

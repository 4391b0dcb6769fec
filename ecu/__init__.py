"""ABS firmware: fixed-point fuzzy controller and variable-zero lag compensator (``abs_ecu``)."""

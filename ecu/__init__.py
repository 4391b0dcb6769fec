"""ABS firmware: the fixed-point fuzzy controller and variable-zero lag compensator (installed as ``abs_ecu``)."""

"""The wire contract: the DBC file and a typed codec around it (installed as ``abs_dbc``)."""

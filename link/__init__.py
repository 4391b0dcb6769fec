"""The plant–ECU link (``abs_link``): how a run's frames flow, tick by tick, and what faults them.

The bottom layer beside the wire contract (:mod:`abs_dbc`), below the plant and the ECU: it
imports only :mod:`abs_dbc` (and the standard library, numpy, python-can), so both nodes and
the bench build on it.

* :mod:`~abs_link.ticks`: the tick protocol, written once, with its pacings (lockstep, real
  time, open loop);
* :mod:`~abs_link.transports`: where the frames go (a direct hand-over, a CAN bus);
* :mod:`~abs_link.run_contract`: what a run over a bus promises, and whether it kept it;
* :mod:`~abs_link.fault_spec`, :mod:`~abs_link.faults`, :mod:`~abs_link.netem_random`: the
  fault model of the link, as text, as a pure function of the frames, and netem's generator.
"""

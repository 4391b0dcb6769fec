"""A hostile bus for the bench: faults as a feature, the fault campaign, fuzzing.

* :mod:`abs_bench.faults.kernel`: the faults the kernel's CAN gateway and netem do;
* :mod:`abs_bench.faults.gateway`: the bench's gateway process for everything else;
* :mod:`abs_bench.faults.link`: the interfaces and the gateway of one run;
* :mod:`abs_bench.faults.campaign` and :mod:`abs_bench.faults.report`: ``abs-bench faults``;
* :mod:`abs_bench.faults.fuzz`: ``abs-bench fuzz``.

The fault model itself belongs to the link and lives beside the plant's transports
(:mod:`abs_link.fault_spec`, :mod:`abs_link.faults`), so the nodes never import the bench.
"""

"""JSBSim as a plant, and the analytic model identified from it.

=================  ================================================================================
module             job
=================  ================================================================================
``plant``          :class:`~.plant.JSBSimPlant`, the adapter behind the Plant interface
``fdm``            loading a silent FDM, its full trim
``log``            JSBSim's log records, captured for error messages
``properties``     every property the adapter reads or writes; the JSBSim aircraft it knows
``settings``       the adapter's numbers (read from ``aircraft_models/data/jsbsim/<model>.yaml``)
``elevator``       the pitch channel of the definition's FCS XML
``thrust``         the thrust map and its inverse
``lateral``        the lateral hold
``compiled``       the plant's half of a compiled control step: its arrays, kernels and view
``failures``       the failure-ready copy of the aircraft definition
``identify``       model identification (``harness fit-model`` is its command line)
=================  ================================================================================

Importing this package imports nothing heavy; its modules import jsbsim.
"""

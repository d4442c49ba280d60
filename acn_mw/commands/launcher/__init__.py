"""The pieces of ``acn up`` (:mod:`acn_mw.commands.up`): its child processes, their supervisor,
the fault executor, the wire observer and the report of what the faults did."""

"""ACFSync: Active Camera Frame Synchronisation (thesis §5.3).

Mode 1 decodes an optical beacon (§5.3.3); mode 2 correlates the visual saliency of
neighbouring cameras (§5.3.4). Both are sans-IO cores fed frame by frame with local-clock
time stamps; they return clock corrections for the node to apply.
"""

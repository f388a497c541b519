"""The CCS engine: pruning, corner weights, the optimistic bound, AOLS and metrics.

Pure numpy/scipy (no torch), so it is fast to import and to test. Values are
maximised; the learner passes them already normalised per objective. Import the
modules themselves (``v2f_cli.ccs.corners``, ...): the package imports nothing.
"""

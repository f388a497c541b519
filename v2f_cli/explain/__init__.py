"""Why this policy and not another: alternatives (paper Algorithm 2, AV2f) and sentences.

The engine is pure: it takes numbers (the chosen policy's values, the evaluated
CCS members, a preference) and a vocabulary, and returns data and text. It reads
no files and needs no torch, so it can be tested exhaustively and reused by any
command that has value vectors at hand.

- :mod:`v2f_cli.explain.alternatives`: which candidates are worth mentioning.
- :mod:`v2f_cli.explain.templates`: the sentences, and the ``--format json`` data.
"""

"""Vector-reward environments: presets, vocabulary, the toy task and the engines.

The package imports nothing on its own, so reading a preset does not load
Gymnasium or MuJoCo (only the engines and :mod:`v2f_cli.envs.single` do).
"""

"""massprops: the command line over the two packages.

``massprops_env`` (the env, standing alone) and ``agents`` (learning on it, depending on the
env) are the libraries; this package holds the ``massprops`` console script and the ``bench``
command, which time both, so that neither library imports the layer above it.
"""

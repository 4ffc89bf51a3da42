"""The batched, compiled numerics under the envs, in five rooms with one job each (no
Gymnasium here): ``physics``, ``world``, ``information``, ``estimation`` and ``engine``. The
allowed imports between them are pinned by ``tests/test_layering.py``.
"""

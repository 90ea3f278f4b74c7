"""Optimisers: the Multipoint Approximation Method (MAM) with a scipy-like face.

``minimize_mam(fun, x0, bounds, constraints=(), options=None, executor=None,
history=None, resume=False) -> MAMResult``; every rule in :class:`MAMOptions`;
:func:`make_executor` for local process pools or a Dask cluster.
"""

from crossgauge.optimise.executors import make_executor
from crossgauge.optimise.mam import MAMOptions, MAMResult, minimize_mam

__all__ = ["minimize_mam", "MAMOptions", "MAMResult", "make_executor"]

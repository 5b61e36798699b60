"""Compiled (numba) kernels: the one private place where planarm's hot loops live.

``planar``  single-state kinematics and dynamics of a planar chain, any n;
``batch``   the same over (B, n) batches.

Kernels take plain float64 arrays and never validate; call them through the
public modules (:mod:`planarm.kinematics`, :mod:`planarm.dynamics`).
"""

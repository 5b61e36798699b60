"""Compiled (numba) kernels: the one private place where planarm's hot loops live.

``planar``     single-state kinematics and dynamics of a planar chain, any n (recursive
               algorithms), dispatching to ``closed`` for small n;
``closed``     SymPy-generated closed-form dynamics for 2-4 links (by ``_generate``);
``regressor``  the linear-in-parameters regressor (by ``_generate_regressor``);
``batch``      the same over (B, n) batches;
``fn``         first-class compiled functions: what the loops take as the law, the
               reference and an arm's dynamics (``Fn``, ``Dyn``), compiled on first use;
``references`` one kernel per kind of reference (set point, circle, splines, paths);
``task``       building blocks of the task-space laws;
``tables``     the time-table lookup of the laws that carry a table in their gains;
``sim``        the plant, the integrators and the closed loop (``Sim``, ``SimBatch``).

The control laws themselves sit beside their classes in :mod:`planarm.controllers`.

Kernels take plain float64 arrays and never validate; call them through the
public modules (:mod:`planarm.kinematics`, :mod:`planarm.dynamics`,
:func:`planarm.simulate`).
"""

"""Compiled (numba) kernels: the one private place where planarm's hot loops live.

``planar``     single-state kinematics and dynamics of a planar chain, any n (recursive
               algorithms), dispatching to ``closed`` for small n;
``closed``     SymPy-generated closed-form dynamics for 2-4 links (by ``_generate``);
``regressor``  the linear-in-parameters regressor (by ``_generate_regressor``);
``batch``      the same over (B, n) batches;
``sim``        references, control laws, integrators and the closed loop;
``warm``       first-run compilation of ``sim`` on two cores (a child process
               compiles the control laws into numba's cache).

Kernels take plain float64 arrays and never validate; call them through the
public modules (:mod:`planarm.kinematics`, :mod:`planarm.dynamics`,
:func:`planarm.simulate`).
"""

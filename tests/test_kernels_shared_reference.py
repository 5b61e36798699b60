"""The batch loop's shared reference table and the loops' cached argument types.

``rk4_batch`` evaluates the reference once for a run of scenarios whose reference
parameters, table and controller model are equal (a sweep of the plant's
uncertainty) into a workspace row per tick (as :func:`planarm.simulate` does for its
one scenario); each scenario must still give exactly what it gives alone with the
reference evaluated a block of ticks at a time (the path past ``REF_TABLE_MAX``
ticks), whether the reference is shared, changes between scenarios, or is undefined
part of the way. The numba types of the loops' structures are looked up from a key
of their fields' kinds; they must be numba's own types.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from numba.core.typing.typeof import Purpose, _typeof_tuple, typeof

import planarm
from planarm._kernels import fn as kfn
from planarm._kernels import sim as ks
from planarm.controllers import make
from planarm.reference import Circle
from planarm.uncertainty import Variation

ARM = planarm.PlanarArm.seed()
CIRCLE = Circle()
T_FINAL = 0.3


S = importlib.import_module("planarm.simulate")   # the module, not the function


def _alone(ctrl, ref, variation, t_final=T_FINAL):
    """One scenario as simulate runs it, but with the reference evaluated a block of
    ticks at a time (``rb`` of REF_BLOCK rows: simulate's path past REF_TABLE_MAX
    ticks): its q and tau."""
    p = S.plan(ARM, ctrl, ref, t_final, method="rk4", control_dt=1e-3, variation=variation)
    loop, args = S._loop_args(p)
    args = (*args[:-5], np.empty((ks.REF_BLOCK, 3, ARM.n)), *args[-4:])  # rb, steps, run
    assert S._call(loop, args) == ks.OK
    _, x, tau, _, _ = S._outputs(loop, args)
    return x[:, :ARM.n], tau


def _assert_rows_equal_alone(br, ctrls, refs, variations):
    for b, (c, r, v) in enumerate(zip(ctrls, refs, variations)):
        q, tau = _alone(c, r, v)
        np.testing.assert_array_equal(br.q[b], q, err_msg=f"scenario {b}")
        np.testing.assert_array_equal(br.tau[b], tau, err_msg=f"scenario {b}")


def test_simulate_evaluates_the_reference_once_per_run_with_the_blocks_numbers():
    ctc = make("smc", ARM)
    v = Variation(payload=0.7, seed=3)
    res = planarm.simulate(ARM, ctc, CIRCLE, T_FINAL, method="rk4", control_dt=1e-3,
                           variation=v)
    q, tau = _alone(ctc, CIRCLE, v)
    np.testing.assert_array_equal(res.q, q)
    np.testing.assert_array_equal(res.tau, tau)


def test_alloc_sizes_the_reference_rows_to_the_ticks_within_the_limit():
    assert ks.alloc(3)[-1].shape == (ks.REF_BLOCK, 3, 3)
    assert ks.alloc(3, 0, 20_000)[-1].shape == (20_001, 3, 3)
    assert ks.alloc(3, 0, 10)[-1].shape == (ks.REF_BLOCK, 3, 3)     # a block holds it
    assert ks.alloc(3, 0, ks.REF_TABLE_MAX + 1)[-1].shape == (ks.REF_BLOCK, 3, 3)


@pytest.mark.parametrize("parallel", [False, True])
def test_a_payload_batch_shares_the_reference_and_equals_simulate_bit_for_bit(parallel):
    ctc = make("ctc", ARM)
    vs = [Variation(payload=0.4 * b, seed=b) for b in range(5)]
    br = planarm.simulate_batch(ARM, [ctc] * 5, CIRCLE, T_FINAL, variations=vs,
                                method="rk4", control_dt=1e-3, trajectories=True,
                                parallel=parallel)
    _assert_rows_equal_alone(br, [ctc] * 5, [CIRCLE] * 5, vs)


def test_scenarios_whose_model_or_reference_changes_get_their_own_reference():
    # the controller's model alternates (b = 1, 3 are designed on a heavier arm), so
    # the reference (solved for the model) is evaluated again at every change
    heavy = ARM.with_payload(1.5) if hasattr(ARM, "with_payload") else \
        Variation(payload=1.5).plant(ARM)
    ctrls = [make("smc", ARM), make("smc", ARM, model=heavy), make("smc", ARM),
             make("smc", ARM, model=heavy), make("smc", ARM)]
    vs = [Variation(payload=0.3 * b) for b in range(5)]
    br = planarm.simulate_batch(ARM, ctrls, CIRCLE, T_FINAL, variations=vs, method="rk4",
                                control_dt=1e-3, trajectories=True, parallel=False)
    assert not np.array_equal(br.q[0], br.q[1])      # the model matters here
    _assert_rows_equal_alone(br, ctrls, [CIRCLE] * 5, vs)


def _unreachable_part_way_sims(k):
    """k Sims of the circle moved out in the kernel's parameters (past the checks of
    simulate), starting at its nearest point and faster, so that the end effector's
    path leaves the workspace part of the way round; the plant's payload differs."""
    p = planarm.simulate.__globals__["plan"]
    out = []
    for b in range(k):
        s = p(ARM, make("ctc", ARM), CIRCLE, 2.0, method="rk4", control_dt=1e-3,
              variation=Variation(payload=0.5 * b)).sim
        rp = s.rp.copy()
        rp[0] = 2.35          # centre: its far point, cx + r, is out of reach
        rp[3] = 3.0           # omega [rad/s]: round in about 2 s
        rp[6] = np.pi         # phase: start at the near point, cx - r
        out.append(s._replace(rp=rp))
    return out


def test_a_shared_reference_undefined_part_way_fails_each_scenario_as_alone():
    stack = planarm.simulate.__globals__["_stack"]
    Plan = planarm.simulate.__globals__["Plan"]
    sims = _unreachable_part_way_sims(3)
    n, m, t_final = 3, sims[0].x0.shape[0], 2.0
    # alone (the block path), for each scenario: its status and failure time
    alone = []
    for s in sims:
        info = np.zeros(4)
        outs = (np.zeros(201), np.zeros((201, m)), np.zeros((201, n)),
                np.zeros((201, ks.ref_cols(n))))
        one = stack([Plan(None, None, None, None, s, None, None)], m)
        st1 = np.zeros(1, dtype=np.int64)
        ks.rk4_batch(one, 0, 1, t_final, 0.01, 1e-3, 1, True, *(o[None] for o in outs),
                     np.zeros((1, ks.acc_size(n))), info[None], st1, *ks.alloc(n),
                     *ks.rk4_steps(one), ks.rk4_run())
        st = st1[0]
        alone.append((st, info.copy(), outs[1].copy()))
    assert all(st == ks.SINGULAR for st, _, _ in alone)
    assert 0.0 < alone[0][1][1] < t_final               # part of the way round
    plans = [Plan(None, None, None, None, s, None, None) for s in sims]
    sb = stack(plans, m)
    B = len(sims)
    info = np.zeros((B, 4))
    status = np.zeros(B, dtype=np.int64)
    outs = (np.zeros((B, 201)), np.zeros((B, 201, m)), np.zeros((B, 201, n)),
            np.zeros((B, 201, ks.ref_cols(n))))
    ks.rk4_batch(sb, 0, B, t_final, 0.01, 1e-3, 1, True, *outs, np.zeros((B, ks.acc_size(n))),
                 info, status, *ks.alloc(n, 0, 2000), *ks.rk4_steps(sb),
                 ks.rk4_run())
    for b, (st, inf, x) in enumerate(alone):
        assert status[b] == st
        np.testing.assert_array_equal(info[b], inf)
        np.testing.assert_array_equal(outs[1][b], x)


def _sims():
    """Sims of a few runs' kinds (circle and set point, noise, an environment)."""
    from planarm import experiments

    p = planarm.simulate.__globals__["plan"]
    out = [p(ARM, make("ctc", ARM), CIRCLE, 0.1, method="rk4", control_dt=1e-3).sim,
           p(ARM, make("pid", ARM), planarm.reference.Setpoint([0.1, 0.2, 0.3]), 0.1,
             method="rk4", control_dt=1e-3,
             variation=Variation(noise_q=1e-4, viscous=0.1)).sim,
           p(ARM, make("pd", ARM), CIRCLE, 0.1).sim]
    press = experiments.get("press")
    out.append(p(ARM, make("impedance", ARM), press.reference, 0.1, q0=press.q0,
                 environment=press.environment).sim)
    return out


def test_the_cached_types_are_numbas_own():
    sims = _sims()
    for s in sims:
        assert typeof(s, Purpose.argument) == _typeof_tuple(s, Purpose.argument)
        assert typeof(s.plant, Purpose.argument) == _typeof_tuple(s.plant, Purpose.argument)
    # a field of another layout, or read-only, is another type, not a cached one
    s = sims[0]
    ro = s.rp.copy()
    ro.flags.writeable = False
    raw = np.zeros(8 * s.G.size + 1, dtype=np.uint8)
    unaligned = np.frombuffer(raw.data, dtype=np.float64, count=s.G.size,
                              offset=1).reshape(s.G.shape)
    assert not unaligned.flags.aligned and unaligned.flags.writeable
    for changed in (s._replace(rp=ro), s._replace(G=np.asfortranarray(np.ones((2, 3)))),
                    s._replace(G=np.ones((3, 4))[:, ::2])):
        got = typeof(changed, Purpose.argument)
        assert got == _typeof_tuple(changed, Purpose.argument)
        assert got != typeof(s, Purpose.argument)
    # an unaligned field is keyed apart and typed as numba types it
    assert kfn._key(s._replace(G=unaligned)) != kfn._key(s)
    assert (typeof(s._replace(G=unaligned), Purpose.argument)
            == _typeof_tuple(s._replace(G=unaligned), Purpose.argument))


def test_an_unknown_field_kind_takes_numbas_own_path():
    s = _sims()[0]
    odd = s._replace(circle=np.True_)        # not a Python bool: not keyed
    assert kfn._key(odd) is None
    assert typeof(odd, Purpose.argument) == _typeof_tuple(odd, Purpose.argument)


def test_a_pickled_fn_leaves_this_process_addresses_and_type_token_behind():
    import pickle

    from planarm._kernels import references as R

    f = R.CIRCLE
    f.compile()
    kfn._fn_type(f)
    assert f._addr is not None and "_nbtype" in f.__dict__
    g = pickle.loads(pickle.dumps(f))
    assert g._addr is None and "_nbtype" not in g.__dict__ and "_native" not in g.__dict__
    assert g.label == f.label and g.sig == f.sig
    out_f, out_g = np.zeros((4, 3, 3)), np.zeros((4, 3, 3))
    s = _sims()[0]
    assert f(s.rp, s.rt, s.model.P, 0.0, 1e-3, out_f) == g(s.rp, s.rt, s.model.P, 0.0, 1e-3,
                                                              out_g) == -1
    np.testing.assert_array_equal(out_f, out_g)

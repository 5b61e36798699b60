"""The learning result of docs/learning-control.md: a residual policy on computed
torque, trained by the cross-entropy method on planarm/Track-v0, against computed
torque, sliding mode and the adaptive law on the same task.

The task is the issue's ILC case: the report's circle (20 s), the plant 20 %
heavier than the controllers' model and carrying an unknown 1 kg payload,
digital control at 1 kHz (RK4 plant), no torque limit. Training runs episodes
of the first ``--steps`` ticks; the learned policy is then evaluated on the whole
20 s. Prints the training curve and a table, and writes the figure
``docs/img/cem-training.png`` (``--out``).

Usage: python scripts/learning_result.py [--iterations 20] [--population 24]
       [--steps 20000] [--seed 0] [--out docs/img/cem-training.png]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def run(iterations=20, population=24, steps=20000, seed=0):
    """Train and evaluate; returns (Cem, learned evaluation, {law: Result})."""
    import planarm
    from planarm.learning import ResidualPolicy, evaluate_policy, train_cem
    from planarm.uncertainty import Variation

    arm = planarm.PlanarArm.seed()
    heavy = Variation(mass_scale=1.2, payload=1.0)
    circle = planarm.experiments.get("circle")
    policy = ResidualPolicy(arm)
    out = train_cem(policy, iterations=iterations, population=population, steps=steps,
                    seed=seed, variation=heavy)
    learned = evaluate_policy(policy, out.theta, variation=heavy)
    laws = {name: circle.run(name, arm, variation=heavy, method="rk4", control_dt=1e-3,
                             dt_out=1e-3) for name in ("ctc", "smc", "adaptive")}
    return out, learned, laws


def figure(out, learned, laws):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 3.6), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    out.plot(ax=ax1)
    ax1.set_yscale("symlog", linthresh=10.0)
    ax1.set_title(f"cross-entropy training ({out.settings['steps']} ticks per episode)")
    names = {"ctc": "computed torque", "smc": "sliding mode", "adaptive": "adaptive"}
    for name, res in laws.items():
        e = np.linalg.norm(res.x[:, :2] - res.x_ref[:, :2], axis=1)
        ax2.semilogy(res.t, np.maximum(e, 1e-6), label=f"{names[name]} "
                     f"({1e3 * res.metrics().rms_task:.3g} mm RMS)")
    ax2.semilogy(learned["t"], np.maximum(learned["distance"], 1e-6), "k",
                 label=f"CEM residual on CTC ({1e3 * learned['rms_task']:.3g} mm RMS)")
    ax2.axvline(out.settings["steps"] * 1e-3, color="grey", ls=":", lw=1)
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("end-effector error [m]")
    ax2.set_title("circle, plant 20 % heavier + 1 kg payload")
    ax2.legend(fontsize=7)
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--population", type=int, default=24)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs" /
                                         "img" / "cem-training.png"))
    a = ap.parse_args(argv)
    t0, c0 = time.perf_counter(), time.process_time()
    out, learned, laws = run(a.iterations, a.population, a.steps, a.seed)
    print(f"trained and evaluated in {time.perf_counter() - t0:.1f} s wall, "
          f"{time.process_time() - c0:.1f} s CPU")
    print("returns:", np.round(out.returns, 2).tolist())
    print("| law | task RMS error [m] | final error [m] |")
    print("|---|---|---|")
    for name, res in laws.items():
        m = res.metrics()
        print(f"| {name} | {m.rms_task:.4g} | {m.final_task:.3g} |")
    print(f"| CEM residual on ctc | {learned['rms_task']:.4g} | "
          f"{learned['distance'][-1]:.3g} |")
    figure(out, learned, laws).savefig(a.out, dpi=110)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()

"""Per-sample cost of the controller block, NumPy vs compiled: ``python -m benchmarks.controller``.

Drives a torque-mode ControllerBlock with the inputs recorded from a liver-scan run
(``tests/data/liver_scan_controller_inputs.npz``: 450 steps of 1 ms, free space -> first contact),
then times, in one process and on CPU time (``time.process_time``, best of ``--repeat``):

* ``planner``  one planner sample (100 Hz in liver-scan): contact/setpoint logic, DS field, planner_step
* ``torque``   one inner sample (1 kHz) through ``step``: reference, e_1, BLF, BFNN, torque map,
  weight update
* ``step``     ``do_step`` of 1 ms averaged over the replay (inputs set through ``set_real``)

for ``controller.compiled`` false (NumPy) and true (the C build, and the in-memory CasADi Function
with ``COSIM_CASADI_CC=0``).
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parent.parent / "tests" / "data" / "liver_scan_controller_inputs.npz"
IN_PORTS = ("sensor.force[*]", "probe.position[*]", "probe.velocity[*]", "robot.q[*]", "robot.qd[*]")


def load_recording(path: str | Path = DATA):
    d = np.load(path)
    return d["inputs"], json.loads(str(d["params"]))


def replay_block(compiled: bool, path: str | Path = DATA, steps: int | None = None,
                 params: dict | None = None):
    """A ControllerBlock stepped through the recording (``params``: parameters set on top of the
    recorded ones); returns ``(block, outputs, cpu_s_per_step)``."""
    from controller.block import ControllerBlock

    rec, rec_params = load_recording(path)
    if steps is not None:
        rec = rec[:steps]
    b = ControllerBlock()
    for k, v in {**rec_params, **(params or {})}.items():
        b.values[b.vr[k]] = v
    b.values[b.vr["controller.compiled"]] = bool(compiled)
    vin = b.vrs(*IN_PORTS)
    b.set_real(vin, rec[0, 1:])
    b.setup_experiment(float(rec[0, 0]))
    b.enter_initialization_mode()
    b.exit_initialization_mode()
    outs = [i for i, v in enumerate(b.variables) if v.causality == "output"]
    rows = []
    t0 = time.process_time()
    for r in rec:
        b.set_real(vin, r[1:])
        b.do_step(float(r[0]), 1e-3)
        rows.append([b.values[i] for i in outs])
    dt = (time.process_time() - t0) / len(rec)
    return b, np.array(rows), dt


def _best(fn, n: int, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        for _ in range(n):
            fn()
        best = min(best, (time.process_time() - t0) / n)
    return best


def measure(compiled: bool, n: int = 200, repeat: int = 5) -> dict:
    b, _, step = replay_block(compiled)
    st = b._st
    tk = b._t0 + st.kp * b._T
    snap = b.get_state()
    k0 = st.k + 1 if st.k % b._N == 0 else st.k     # an inner sample with no planner sample
    tj = b._t0 + k0 * b._Tin

    def inner():
        st.k = k0
        b.step(tj, b._Tin)

    torque = _best(inner, n, repeat)
    b.set_state(snap)
    planner = _best(lambda: b._planner_sample(tk), max(n // 4, 10), repeat)
    b.set_state(snap)
    backend = "numpy"
    if compiled:
        inner, planner_c = b._inner_compiled, b._planner_compiled
        backend = (inner.fast.backend if inner is not None else "numpy") + "/" + ("c" if planner_c is not None else "numpy")
    return dict(backend=backend, planner_us=planner * 1e6, torque_us=torque * 1e6, step_us=step * 1e6)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.controller", description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="calls per timing")
    ap.add_argument("--repeat", type=int, default=5, help="timings (best is reported)")
    ap.add_argument("--no-vm", action="store_true", help="skip the in-memory CasADi Function variant")
    a = ap.parse_args(argv)
    rows = [("numpy", measure(False, a.n, a.repeat)), ("compiled", measure(True, a.n, a.repeat))]
    if not a.no_vm:
        old = os.environ.get("COSIM_CASADI_CC")
        os.environ["COSIM_CASADI_CC"] = "0"
        try:
            rows.append(("compiled, no cc", measure(True, a.n, a.repeat)))
        finally:
            if old is None:
                del os.environ["COSIM_CASADI_CC"]
            else:
                os.environ["COSIM_CASADI_CC"] = old
    print("controller per-sample CPU time (liver-scan recording, torque mode; us, best of "
          f"{a.repeat} x {a.n})")
    print(f"{'path':<17} {'backend (inner/planner)':<24} {'planner':>9} {'torque':>9} {'do_step avg':>12}")
    for name, r in rows:
        print(f"{name:<17} {r['backend']:<24} {r['planner_us']:9.1f} {r['torque_us']:9.1f} {r['step_us']:12.1f}")
    base = rows[0][1]
    for name, r in rows[1:]:
        print(f"speed-up {name}: planner x{base['planner_us'] / r['planner_us']:.1f}, "
              f"torque x{base['torque_us'] / r['torque_us']:.1f}, step x{base['step_us'] / r['step_us']:.1f}")


if __name__ == "__main__":
    main()

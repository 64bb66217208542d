"""Case 2 is well damped on the exact-tracking plant (overshoot <= 25 % of each F_d step, no
sign-alternating ringing), the paper's 100 Hz setting rings on it, and the exact-tracking plant puts
the probe where the planner says."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from plant.block import ProbePlant
from plant.checks import make

ROOT = Path(__file__).resolve().parents[2]
H = 1e-3


def _run(out: Path, stop: float, *sets: str):
    args = [sys.executable, "-m", "cosim.cli", "run", "case2", "-q", "--no-criteria", "--stop-time", str(stop), "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    r = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    tab = pq.read_table(out / "results.parquet")
    return json.loads((out / "metrics.json").read_text()), {n: tab.column(n).to_numpy() for n in tab.column_names}


def step_response(c, planner_period_s):
    """Per F_d step after the first (time, step N, overshoot as a fraction of the step, number of
    sign alternations of the error between consecutive planner samples over 0.3 s, counting only
    errors above 5 % of the step)."""
    t = c["time"]
    fe, fd = c["plant.contact.force_normal"], c["controller.force.desired_normal"]
    jumps = np.flatnonzero(np.abs(np.diff(fd)) > 0.1) + 1
    out = []
    for a in jumps[1:]:                      # the first is the contact (0 -> 5 N)
        step = fd[a] - fd[a - 1]
        seg = slice(a, a + int(round(2.0 / H)))
        over = (np.max(fe[seg]) - fd[a]) / step
        k = int(round(planner_period_s / H))
        e = (fe - fd)[a:a + int(round(0.3 / H)):k]
        big = np.abs(e) > 0.05 * abs(step)
        alt = int(np.sum((np.sign(e[1:]) != np.sign(e[:-1])) & big[1:] & big[:-1]))
        out.append((float(t[a]), float(step), float(over), alt))
    return out


def test_case2_is_well_damped(tmp_path):
    m, c = _run(tmp_path, 22.0)
    assert m["status"] == "ok"
    resp = step_response(c, 1e-3)
    assert [(round(r[0], 2), r[1]) for r in resp] == [(10.0, 4.0), (20.0, 4.0)]
    for t, step, over, alt in resp:
        assert over <= 0.25, f"overshoot {over:.0%} of the step at {t} s"
        assert alt == 0, f"{alt} sign alternations after the step at {t} s"


def test_the_papers_100Hz_setting_rings_on_exact_tracking(tmp_path):
    _, c = _run(tmp_path, 11.0, "components.controller.parameters.controller.rate=100",
                "components.controller.step_multiple=10")
    [(t, step, over, alt)] = step_response(c, 1e-2)
    assert over > 0.25 and alt >= 5, (over, alt)


def test_exact_tracking_puts_the_tip_on_the_command():
    b = make(ProbePlant, {"probe.position_cmd[*]": [0.1, 0.2, 0.3], "probe.velocity_cmd[*]": [0.5, 0.0, -1.0]},
             **{"probe.tracking": "exact", "tissue.environment": "none"})
    for k in range(3):
        b.do_step(k * H, H)
    assert b.get_by_name("probe.position[*]") == pytest.approx([0.1 + 3 * H * 0.5, 0.2, 0.3 - 3 * H], abs=1e-15)
    assert b.get_by_name("probe.velocity[*]") == [0.5, 0.0, -1.0]
    b.set_real(b.vrs("probe.position_cmd[*]"), [0.0, 0.0, 0.0])   # a new command: from where it says
    b.do_step(3 * H, H)
    assert b.get_by_name("probe.position[*]") == pytest.approx([0.5 * H, 0.0, -H], abs=1e-15)
    s = b.get_state()
    b.do_step(4 * H, H)
    p1 = b.get_by_name("probe.position[*]")
    b.set_state(s)
    b.do_step(4 * H, H)
    assert b.get_by_name("probe.position[*]") == p1
    with pytest.raises(Exception, match="probe.tracking"):
        make(ProbePlant, **{"probe.tracking": "perfect"})

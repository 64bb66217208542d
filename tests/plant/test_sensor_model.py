"""The F/T sensor model a datasheet fills in (plant/sensor.py): bias, quantisation and delay on
both plants (the Panda's through its compiled step kernel), the named sensor classes and their
overrides, the sensor's state, and bad values."""
import math

import numpy as np
import pytest

from cosim.block import BlockError
from plant.block import PandaPlant, ProbePlant
from plant.checks import make
from plant.robot import DEFAULT_Q_START, gravity_torques, make_robot
from plant.sensor import MODELS, FTSensor, SensorSettings, resolve

H = 1e-3
TAU = gravity_torques(make_robot(), DEFAULT_Q_START)
#: each plant pressing on its tissue: (class, inputs, tissue parameters)
PRESSED = {
    # pushed into a flat tissue, no servo spring: the push is the contact force, sliding along x
    "probe": (ProbePlant, lambda k: {"probe.force_cmd[3]": -3.0 - math.sin(k / 20),
                                     "probe.velocity_cmd[1]": 0.02},
              {"tissue.surface_height": 0.0, "tissue.friction": 0.2, "servo.stiffness": 0.0,
               "servo.damping": 20.0}),
    # the tip starts 0.2 mm inside a flat tissue; joint 2 presses, joint 6 wiggles
    "panda": (PandaPlant, lambda k: {"robot.tau[*]": [*TAU[:1], TAU[1] + 5.0 * min(1.0, k / 100),
                                                      *TAU[2:5], TAU[5] + 0.2 * math.sin(k / 30), TAU[6]]},
              {"tissue.environment": "flat", "tissue.surface_height": 0.3002}),
}
NOISY = {"sensor.noise_std": 0.1, "sensor.torque_noise_std": 0.01, "sensor.drift_rate": 0.05,
         "sensor.cutoff": 30.0, "sensor.seed": 4}


def _trace(plant, steps=200, **params):
    """(measured force and torque, true contact force) per step of a pressing plant."""
    cls, inputs, tissue = PRESSED[plant]
    b = make(cls, None, **{**tissue, **params})
    meas = [b.get_by_name("sensor.force[*]", "sensor.torque[*]")]    # t0's sample first
    true = [b.get_by_name("contact.force[*]")]
    for k in range(steps):
        for name, x in inputs(k).items():
            b.set_real(b.vrs(name), x if isinstance(x, list) else [x])
        b.do_step(k * H, H)
        meas.append(b.get_by_name("sensor.force[*]", "sensor.torque[*]"))
        true.append(b.get_by_name("contact.force[*]"))
    return np.array(meas), np.array(true)


@pytest.mark.parametrize("plant", list(PRESSED))
def test_a_bias_shifts_the_measured_force_by_the_bias(plant):
    bias = {"sensor.force_bias[1]": 0.3, "sensor.force_bias[2]": -0.2, "sensor.force_bias[3]": 0.7,
            "sensor.torque_bias[1]": 0.01, "sensor.torque_bias[2]": 0.0, "sensor.torque_bias[3]": -0.02}
    base, true = _trace(plant, **NOISY)
    shifted, true_b = _trace(plant, **NOISY, **bias)
    assert np.array_equal(true, true_b)                 # an open loop: the tissue is pressed alike
    assert np.abs(true[:, 2]).max() > 0.15             # and it is pressed
    np.testing.assert_allclose(shifted - base, np.tile(list(bias.values()), (len(base), 1)),
                               rtol=0, atol=1e-12)
    # the other way: another bias shifts it by that bias, not by the first
    other, _ = _trace(plant, **NOISY, **{"sensor.force_bias[3]": -0.4})
    assert np.allclose(other[:, 2] - base[:, 2], -0.4, atol=1e-12)
    assert not np.allclose(other[:, 2] - base[:, 2], 0.7, atol=0.1)


@pytest.mark.parametrize("plant", list(PRESSED))
@pytest.mark.parametrize("delay", [1, 7])
def test_a_delay_shifts_it_by_that_many_samples(plant, delay):
    now, _ = _trace(plant, **NOISY)
    late, _ = _trace(plant, **NOISY, **{"sensor.delay": delay})
    assert np.array_equal(late[delay:], now[:-delay])                # bit for bit, d samples late
    assert np.array_equal(late[:delay], np.tile(now[0], (delay, 1)))  # the line starts at t0's sample
    assert not np.array_equal(late[delay + 1:], now[:-delay - 1])    # by d samples, not d + 1


def test_the_step_kernel_publishes_bit_for_bit_what_the_sensor_publishes_itself():
    # without a delay the Panda's step kernel biases and quantises the sample; with one, the
    # sensor does it in Python: one sample apart, the two are the same bits
    pub = {"sensor.force_bias[1]": 0.3, "sensor.force_bias[3]": -0.7, "sensor.torque_bias[2]": 0.01,
           "sensor.force_resolution": 1.0 / 16.0, "sensor.torque_resolution": 1.0 / 752.0}
    b = make(PandaPlant, None, **PRESSED["panda"][2], **NOISY, **pub)
    assert b.model.step_kernel.publishes and not b._publish_here
    d = make(PandaPlant, None, **PRESSED["panda"][2], **NOISY, **pub, **{"sensor.delay": 1})
    assert not d.model.step_kernel.publishes and d._publish_here
    now, _ = _trace("panda", **NOISY, **pub)
    late, _ = _trace("panda", **NOISY, **pub, **{"sensor.delay": 1})
    assert np.array_equal(late[1:], now[:-1])
    assert len(np.unique(now[:, 2])) >= 4                              # the force moved over the grid
    filtered, _ = _trace("panda", **NOISY, **{"sensor.force_bias[1]": 0.3})
    assert not np.array_equal(now[:, 2], filtered[:, 2])               # and it was quantised


@pytest.mark.parametrize("plant", list(PRESSED))
def test_quantisation_puts_every_channel_on_its_resolution_grid(plant):
    rf, rt = 1.0 / 16.0, 1.0 / 752.0
    fine, _ = _trace(plant, **NOISY)
    coarse, _ = _trace(plant, **NOISY, **{"sensor.force_resolution": rf, "sensor.torque_resolution": rt})
    grid = np.array([rf] * 3 + [rt] * 3)
    steps = coarse / grid
    assert np.abs(steps - np.round(steps)).max() < 1e-9             # whole steps of the resolution
    assert np.all(np.abs(coarse - fine) <= grid / 2 + 1e-15)         # the nearest step
    assert len(np.unique(coarse[:, 2])) >= 4                        # the force moved over several steps
    assert not np.array_equal(fine / grid, np.round(fine / grid))   # unquantised: off the grid


def test_the_sensor_classes_fill_what_is_unset_and_a_value_given_overrides_them():
    ati, src = resolve({"sensor.model": "ati-mini45"})
    assert (ati.force_resolution, ati.torque_resolution) == (1.0 / 16.0, 1.0 / 752.0)
    assert ati.noise_std == 1.0 / 32.0 and ati.delay == 0 and ati.force_bias == (0.0, 0.0, 0.0)
    assert "ATI" in src["sensor.force_resolution"] and "Mini45" in src["sensor.force_resolution"]
    # a value given overrides the class, 0 included; a NaN is unset and stays the class's
    given, src = resolve({"sensor.model": "ati-mini45", "sensor.noise_std": 0.0,
                          "sensor.force_resolution": 0.1, "sensor.delay": 3, "sensor.cutoff": math.nan})
    assert (given.noise_std, given.force_resolution, given.delay) == (0.0, 0.1, 3)
    assert given.torque_resolution == 1.0 / 752.0 and given.cutoff == 0.0
    assert src["sensor.noise_std"] == "given" and src["sensor.cutoff"] != "given"
    franka, src = resolve({"sensor.model": "franka-estimate"})
    assert franka.noise_std == 0.5 and 0.9 < math.hypot(*franka.force_bias) < 1.1
    assert franka.cutoff > 0.0 and "O_F_ext_hat_K" in src["sensor.noise_std"]
    assert "libfranka" in src["sensor.cutoff"]
    # custom (the default) is today's sensor: the values given, the torque noise the force's number
    custom, _ = resolve({"sensor.noise_std": 0.05, "sensor.cutoff": 4.0})
    assert custom == SensorSettings(noise_std=0.05, torque_noise_std=0.05, cutoff=4.0)
    assert resolve({})[0] == SensorSettings()
    assert set(MODELS) == {"custom", "ati-mini45", "franka-estimate"}


@pytest.mark.parametrize("plant", list(PRESSED))
def test_a_named_class_is_what_its_values_given_one_by_one_give(plant):
    ati = resolve({"sensor.model": "ati-mini45"})[0]
    by_name, _ = _trace(plant, 100, **{"sensor.model": "ati-mini45", "sensor.seed": 2})
    spelled = {"sensor.noise_std": ati.noise_std, "sensor.torque_noise_std": ati.torque_noise_std,
               "sensor.drift_rate": 0.0, "sensor.cutoff": 0.0, "sensor.force_resolution": 1 / 16,
               "sensor.torque_resolution": 1 / 752, "sensor.seed": 2}
    by_value, _ = _trace(plant, 100, **spelled)
    assert np.array_equal(by_name, by_value)
    other, _ = _trace(plant, 100, **{**spelled, "sensor.force_resolution": 0.0})
    assert not np.array_equal(by_name, other)


@pytest.mark.parametrize("plant", list(PRESSED))
def test_a_restored_plant_measures_identically_through_its_delay_line(plant):
    cls, inputs, tissue = PRESSED[plant]
    b = make(cls, None, **{**tissue, **NOISY, "sensor.delay": 5, "sensor.force_resolution": 0.01,
                           "sensor.force_bias[3]": 0.2})

    def run(k0, n):
        rows = []
        for k in range(k0, k0 + n):
            for name, x in inputs(k).items():
                b.set_real(b.vrs(name), x if isinstance(x, list) else [x])
            b.do_step(k * H, H)
            rows.append(b.get_by_name("sensor.force[*]", "sensor.torque[*]"))
        return rows

    run(0, 60)
    state = b.get_state()
    ref = run(60, 30)
    run(90, 11)                      # moves on, the delay line with it
    b.set_state(state)
    assert run(60, 30) == ref


def test_ftsensor_alone_publishes_bias_quantisation_and_delay_in_that_order():
    s = FTSensor.from_settings(SensorSettings(force_bias=(0.0, 0.0, 0.04), force_resolution=0.1,
                                              delay=2))
    out = [s.measure([0.0, 0.0, f, 0.0, 0.0, 0.0], H)[2] for f in (1.0, 1.02, 1.2, 1.3)]
    # 1.04 -> 1.0, 1.06 -> 1.1, 1.24 -> 1.2: two samples late, the first one held before
    assert out == pytest.approx([1.0, 1.0, 1.0, 1.1], abs=1e-15)
    assert FTSensor(0.05, 0.02, 4.0, 1).publishes is False     # today's sensor: nothing to publish


@pytest.mark.parametrize("cls", [ProbePlant, PandaPlant])
@pytest.mark.parametrize("params,pattern", [
    ({"sensor.model": "ati-45"}, r"sensor\.model.*ati-45"),
    ({"sensor.delay": -2}, r"sensor\.delay.*-2"),
    ({"sensor.noise_std": -0.1}, r"sensor\.noise_std.*-0\.1"),
    ({"sensor.force_resolution": -1.0}, r"sensor\.force_resolution.*-1"),
    ({"sensor.force_bias[2]": math.inf}, r"sensor\.force_bias\[2\].*inf"),
])
def test_bad_sensor_values_name_the_parameter(cls, params, pattern):
    with pytest.raises(BlockError, match=pattern):
        make(cls, **params)


def test_a_filtered_sensor_starts_settled_so_its_first_sample_carries_no_raw_noise():
    """The Panda's 0.5 N estimate through a 4 Hz low-pass: from t0 it reads what a filter running
    before t0 reads (true value, filtered noise), not one raw noisy sample of about 1 N."""
    def at_rest(cutoff):
        s = FTSensor.from_settings(SensorSettings(noise_std=0.5, torque_noise_std=0.05, cutoff=cutoff),
                                   seed=2)
        return np.array([s.measure([0.0] * 6, h)[:3] for h in (0.0, *[H] * 2000)])

    settled = at_rest(4.0)
    assert np.all(settled[0] == 0.0)
    alpha = 1.0 - math.exp(-2.0 * math.pi * 4.0 * H)
    stationary = 0.5 * math.sqrt(alpha / (2.0 - alpha))          # the filtered noise's std
    assert np.std(settled[500:]) == pytest.approx(stationary, rel=0.2)
    assert np.abs(settled).max() < 6 * stationary < 0.5
    raw = at_rest(0.0)                                           # unfiltered: every sample raw
    assert np.linalg.norm(raw[0]) > 0.2 and np.std(raw) == pytest.approx(0.5, rel=0.1)


def _parameter_table(html):
    import re

    section = html.split('id="parameters"')[1].split("</section>")[0]
    rows = re.findall(r'<tr class="parameter"[^>]*><td class="key">(.*?)</td><td class="num">(.*?)</td>'
                      r'<td>(.*?)</td><td>(.*?)</td></tr>', section)
    return {k: (v, u, src) for k, v, u, src in rows}


def test_the_report_names_every_sensor_value_and_where_it_comes_from(tmp_path):
    import json

    import cosim

    key = "system.components.plant.parameters."
    cosim.run("liver-scan-franka", stop_time=0.01, use="block", prediction=False, check=False,
              out=tmp_path / "franka")
    recorded = json.loads((tmp_path / "franka" / "provenance.json").read_text())["parameters"]
    assert recorded[key + "sensor.noise_std"]["value"] == 0.5
    assert "O_F_ext_hat_K" in recorded[key + "sensor.noise_std"]["source"]
    table = _parameter_table((tmp_path / "franka" / "report.html").read_text())
    assert table[key + "sensor.force_bias[3]"][:2] == ("0.7", "N")
    assert "up to about 1 N" in table[key + "sensor.force_bias[3]"][2]
    assert "libfranka" in table[key + "sensor.cutoff"][2]
    assert table[key + "sensor.model"] == ("franka-estimate", "", "scenario")
    assert table[key + "sensor.seed"][2] == "scenario"
    # liver-scan: the ATI class under the scenario's own noise, drift and cutoff
    cosim.run("liver-scan", stop_time=0.01, use="block", prediction=False, check=False,
              out=tmp_path / "ati")
    table = _parameter_table((tmp_path / "ati" / "report.html").read_text())
    assert table[key + "sensor.model"] == ("ati-mini45", "", "scenario")
    assert table[key + "sensor.noise_std"] == ("0.05", "N", "scenario")
    assert table[key + "sensor.cutoff"] == ("4", "Hz", "scenario")
    assert table[key + "sensor.force_resolution"][:2] == ("0.0625", "N")
    assert "1/16 N" in table[key + "sensor.force_resolution"][2]
    assert table[key + "sensor.torque_resolution"][:2] == ("0.00132979", "N.m")
    assert "tared" in table[key + "sensor.force_bias[3]"][2]
    # the other way: the custom class gives only the numbers a scenario gives; the rest is 0
    cosim.run("liver-scan", {"components.plant.parameters.sensor.model": "custom"}, stop_time=0.01,
              use="block", prediction=False, check=False, out=tmp_path / "ft")
    table = _parameter_table((tmp_path / "ft" / "report.html").read_text())
    assert table[key + "sensor.noise_std"] == ("0.05", "N", "scenario")
    assert table[key + "sensor.force_resolution"][0] == "0"
    assert "custom" in table[key + "sensor.force_resolution"][2]
    assert table[key + "sensor.torque_noise_std"][0] == "0.05"      # custom: the force's number


@pytest.mark.parametrize("block_steps", [1, 7, 64])
def test_the_random_stream_is_the_same_whatever_its_block_and_across_a_restore(monkeypatch, block_steps):
    """The sensor draws its normals in blocks of ``_BLOCK_STEPS`` steps; its readings are those of
    the default block bit for bit, and a restore mid-block continues the same stream."""
    import plant.sensor as sensor_module

    def readings(n_blocks=None):
        if n_blocks is not None:
            monkeypatch.setattr(sensor_module, "_BLOCK_STEPS", n_blocks)
        s = FTSensor(0.05, 0.02, 4.0, 3)
        true6 = [1.0, -2.0, 3.0, 0.1, 0.2, -0.3]
        out = [s.measure(true6, 1e-3) for _ in range(90)]
        saved = s.get_state()
        ahead = [s.measure(true6, 1e-3) for _ in range(40)]
        s.set_state(saved)
        again = [s.measure(true6, 1e-3) for _ in range(40)]
        return out + ahead, again == ahead

    reference, _ = readings()
    got, restored = readings(block_steps)
    assert got == reference
    assert restored
    assert len({r[2] for r in got}) > 100          # a noisy reading: the test sees the stream

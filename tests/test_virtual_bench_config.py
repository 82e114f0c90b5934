"""The virtual bench's configuration file: engineering units in, SI out, bad keys and units refused."""

from __future__ import annotations

import pytest

from bench_data.errors import BadInputError
from workbench.virtual_bench.campaign import CampaignConfig
from workbench.virtual_bench.config import load_campaign_config
from workbench.virtual_bench.rig import LPM

TOML = """
leakage_load = 0.6
[acquisition]
sample_rate = "0.5 kHz"
oversampling = 3
channels = ["time", "position_command", "rod_position", "rod_lvdt_v1", "rod_lvdt_v2"]
[acquisition.sensors.p1]
noise = "0.3 bar"
bits = 14
[bench.reducer]
droop = "0.5 bar/(L/min)"
setting_error = 1e5
[bench.oil]
start_mean = "35 degC"
start_spread = "2 K"
[bench.flowmeter]
time_constant = "1500 ms"
resolution = "0.001 L/min"
[procedure]
steady_time = "4 s"
restrictor_iterations = 2
"""


def write(tmp_path, text):
    path = tmp_path / "bench.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_config_file_values_arrive_in_si_and_the_rest_keeps_its_defaults(tmp_path):
    config = load_campaign_config(write(tmp_path, TOML))
    default = CampaignConfig()
    assert config.leakage_load == 0.6
    assert config.acquisition.sample_rate == 500.0 and config.acquisition.oversampling == 3
    assert config.acquisition.channels == (
        "time", "position_command", "rod_position", "rod_lvdt_v1", "rod_lvdt_v2")
    p1 = config.acquisition.sensors["p1"]
    assert p1.noise == pytest.approx(0.3e5) and p1.bits == 14
    assert p1.high == default.acquisition.sensors["p1"].high
    assert config.acquisition.sensors["p2"] == default.acquisition.sensors["p2"]
    assert config.bench.reducer.droop == pytest.approx(0.5e5 / LPM)
    assert config.bench.reducer.setting_error == 1e5  # a bare number is SI
    assert config.bench.oil.start_mean == pytest.approx(308.15) and config.bench.oil.start_spread == 2.0
    assert config.bench.flowmeter.time_constant == pytest.approx(1.5)
    assert config.bench.flowmeter.resolution == pytest.approx(0.001 * LPM)
    assert config.bench.load_actuator == default.bench.load_actuator
    assert config.procedure.steady_time == 4.0 and config.procedure.restrictor_iterations == 2
    assert config.procedure.hold_time == default.procedure.hold_time


@pytest.mark.parametrize(("text", "message"), [
    ("[acquisition]\nsample_rat = 1000", "bench.toml: acquisition.sample_rat: unknown key"),
    ("[bench.flowmeter]\ntime_constant = \"2 Hz\"", "bench.toml: bench.flowmeter.time_constant: '2 Hz' is not a "
                                                    "quantity in s"),
    ("[bench.oil]\nstart_spread = \"3 degC\"", "bench.toml: bench.oil.start_spread: '3 degC' is not a quantity"),
    ("[acquisition.sensors.p9]\nnoise = 1", "bench.toml: acquisition.sensors.p9: no analog sensor"),
    ("[acquisition]\noversampling = 2.5", "bench.toml: acquisition.oversampling: must be a whole number"),
    ("[acquisition]\nchannels = [\"rod_position\"]", "bench.toml: acquisition.channels: must include 'time'"),
    ("[bench.pump]\nx = 1", "bench.toml: bench.pump: unknown key"),
    ("[procedure\n", "bench.toml: not valid TOML"),
])
def test_bad_config_files_are_one_line_errors(tmp_path, text, message):
    with pytest.raises(BadInputError) as err:
        load_campaign_config(write(tmp_path, text))
    assert str(err.value).split("/")[-1].startswith(message)

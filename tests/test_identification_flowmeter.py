"""A held-out injected-leakage run's by-pass prediction carries the flowmeter's stated uncertainty (issue 14
item 3, the part built): hand-computed cases of `identification.leakage.flowmeter_relative_u95`."""

import numpy as np
import pytest

from identification.data import RunData
from identification.leakage import flowmeter_relative_u95

LPM = 1e-3 / 60.0


def _run(**extra) -> RunData:
    t = np.arange(3) * 0.002
    return RunData("s100_l30_q2p00", t, {"delta_p": np.zeros(3)}, {"extra": extra})


def test_the_stated_accuracy_of_a_steady_reading_is_its_95_percent_band():
    # 2 L/min read, stated +-(1 % of reading + 0.02 L/min): +-0.04 L/min, 2 % of the reading
    run = _run(leakage_flowmeter_steady=-2.0 * LPM, flowmeter_accuracy_of_reading=0.01,
               flowmeter_accuracy_floor=0.02 * LPM)
    assert flowmeter_relative_u95(run) == pytest.approx(0.02, rel=1e-12)
    # a small reading is dominated by the floor: 0.5 L/min -> (0.005 + 0.02) / 0.5 = 5 %
    small = _run(leakage_flowmeter_steady=0.5 * LPM, flowmeter_accuracy_of_reading=0.01,
                 flowmeter_accuracy_floor=0.02 * LPM)
    assert flowmeter_relative_u95(small) == pytest.approx(0.05, rel=1e-12)


def test_without_the_flowmeter_figures_the_uncertainty_is_unknown():
    assert flowmeter_relative_u95(_run(leakage_flowmeter_steady=2.0 * LPM)) is None
    assert flowmeter_relative_u95(_run(flowmeter_accuracy_of_reading=0.01)) is None

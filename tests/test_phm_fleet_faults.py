"""Each Table-1 fault, injected at its severe level into the reference unit, moves its own feature beyond the
healthy spread, and the other features stay inside it, except the cross-effects measured and documented in
docs/FLEET.md (which are asserted too, so a change of them shows)."""

from __future__ import annotations

import numpy as np
import pytest

from phm.features import FEATURE_MODE, FEATURES, FeatureSpec, window_features
from phm.fleet import FAULT_MODES, FleetConfig, _model, _sensors, fault_updates, reference_unit
from workbench.simulation import simulate
from workbench.simulation.flight import draw_flight

#: Cross-effects above 3 healthy sigmas (docs/FLEET.md): a weaker spring also slows the spool's dynamic gain
#: relative to its static one; a blocked jet pipe lowers the servo-valve gain like weak magnets; a shorted LVDT
#: winding scales the rod position, and so the rod speed that gates f_HALeak.
CROSS = {("feedback_spring", "f_SVjpo"), ("jet_pipe_blockage", "f_SVtm"), ("lvdt_short", "f_HALeak")}
#: Near the 3-sigma line, not asserted either way: a leak makes the loop hold a null current against the leakage
#: flow (f_SVjpd: 2.4 sigma on these three 1.5 s windows, 5.5 on four 2 s windows; the seed notes the null-bias
#: confidence rising with the leak) and raises the current per spool motion (f_SVtm, ~3.4 sigma).
BORDERLINE = {("internal_leakage", "f_SVtm"), ("internal_leakage", "f_SVjpd")}


@pytest.fixture(scope="module")
def shifts():
    model, unit = _model(), reference_unit()
    spec = FeatureSpec(rated_current=unit["current_limit"], lvdt_sum_voltage=unit["lvdt_sum_voltage"])
    # f_HALeak from cruise windows (where the rod holds its load: the only phase the diagnosis watches it in with
    # descent; in approach it is mostly undefined), every other feature from approach windows
    windows = {"approach": [], "cruise": []}
    for seed in (301, 302, 303):
        fl = draw_flight(seed)
        for name, found in windows.items():
            ph = fl.phase(name)
            found.append((fl, ph.start + 0.5 * ph.duration))

    def features(params):
        rows = {}
        for phase, found in windows.items():
            rows[phase] = []
            for fl, t0 in found:
                res = simulate(model, params, fl.window_inputs(t0, 1.5), rtol=1e-4)
                f = window_features(_sensors(res, fl.window_rng(t0, 3)), 1e-3, spec)
                rows[phase].append([f[name] for name in FEATURES])
        out = np.array(rows["approach"])
        out[:, FEATURES.index("f_HALeak")] = np.array(rows["cruise"])[:, FEATURES.index("f_HALeak")]
        return out

    healthy = features(unit)
    spread = healthy.std(axis=0, ddof=1)
    levels = FleetConfig().faults.levels
    z = {}
    for mode in FAULT_MODES:
        faulty = features(unit.replace(fault_updates(unit, mode, levels[mode][2])))
        z[mode] = dict(zip(FEATURES, ((faulty - healthy) / spread).mean(axis=0), strict=True))  # paired windows
    return z


@pytest.mark.parametrize("mode", list(FAULT_MODES))
def test_each_fault_moves_its_own_feature_and_only_that_one(shifts, mode):
    own = {m: f for f, m in FEATURE_MODE.items()}[mode]
    z = shifts[mode]
    assert z[own] > 3.0, (mode, z)
    for name in FEATURES:
        if name == own or (mode, name) in BORDERLINE:
            continue
        if (mode, name) in CROSS:
            assert z[name] > 3.0, (mode, name, z[name])
        else:
            assert z[name] < 3.0, (mode, name, z[name])

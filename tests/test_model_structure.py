"""The model's contract: names, units, layout, consistent initial states, and that plain CasADi integrators
(IDAS on the DAE, CVODES on the rootfinder ODE form) run on it from `initial_state`."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from bench_data.channels import CHANNELS
from bench_data.errors import BadInputError
from workbench.model import INPUT_NAMES, ModelConfig, ParameterSet, build_model

NOMINAL = ParameterSet.nominal()
CONFIGS = [ModelConfig(standby=False, load="bench"), ModelConfig(standby=True, load="bench"),
           ModelConfig(standby=True, load="aero")]


@pytest.mark.parametrize("config", CONFIGS)
def test_outputs_are_the_bench_channels_in_si(config):
    model = build_model(config)
    for channel in CHANNELS.values():
        if channel.name != "time":
            assert channel.name in model.output_names
            assert model.output_units[channel.name] == channel.si_unit, channel.name
    assert len(set(model.output_names)) == len(model.output_names)
    assert model.y.numel() == len(model.output_names)


def test_layout_and_sizes():
    single, pair = build_model(CONFIGS[0]), build_model(CONFIGS[1])
    assert single.param_names == pair.param_names == NOMINAL.names
    assert single.input_names == pair.input_names == INPUT_NAMES
    assert single.x.numel() == len(single.state_names) == 17 and single.z.numel() == 1
    assert pair.x.numel() == len(pair.state_names) == 32 and pair.z.numel() == 2
    assert all(n.startswith("b_") for n in pair.state_names[15:30])
    assert build_model(CONFIGS[1]) is pair  # built once per structure
    dae = pair.dae_dict()
    assert dae["p"].numel() == len(NOMINAL) + len(INPUT_NAMES)


def test_bad_names_give_one_line_errors():
    model = build_model(CONFIGS[0])
    with pytest.raises(BadInputError) as err:
        model.inputs(supply_presure=1e7)
    assert str(err.value).startswith("supply_presure: unknown input (known: position_command, supply_pressure,")
    with pytest.raises(BadInputError) as err:
        ModelConfig(load="wind")
    assert str(err.value) == "load: must be 'bench' or 'aero', got 'wind'"


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("command,load", [(0.0, 0.0), (12e-3, 60e3), (-30e-3, -45e3)])
def test_initial_state_is_a_consistent_steady_state(config, command, load):
    model = build_model(config)
    u = model.inputs(position_command=command, load_force=load, dynamic_pressure=3e4, true_airspeed=160,
                     angle_of_attack=0.05)
    x0, z0 = model.initial_state(NOMINAL, u)
    assert np.max(np.abs(np.asarray(model.f_ode(x0, z0, u, NOMINAL.values)))) < 1e-6
    assert np.max(np.abs(np.asarray(model.f_alg(x0, z0, u, NOMINAL.values)))) < 1e-9
    out = model.outputs(x0, z0, u, NOMINAL)
    assert out["rod_position"] == pytest.approx(command, abs=1e-9)
    assert abs(out["spool_position"]) < 0.05e-3  # near null
    if config.load == "bench":
        # the pistons carry the external load (links and attachments at rest); a by-pass unit adds
        # pr (A1 - A2) from its return-pressure chambers
        total = out["piston_force"] + out.get("b_piston_force", 0.0)
        assert total == pytest.approx(load, abs=1e-6 * 155e3)


def _integrate(plugin, dae, x0, z0, pu, grid):
    opts = {"abstol": 1e-10, "reltol": 1e-10, "max_num_steps": 200000}
    F = ca.integrator("F", plugin, dae, 0.0, grid, opts)
    args = {"x0": x0, "p": pu} if "z" not in dae else {"x0": x0, "z0": z0, "p": pu}
    return np.asarray(F(**args)["xf"])


def test_idas_holds_the_initial_state_and_cvodes_on_the_ode_form_agrees():
    model = build_model(CONFIGS[0])
    u0 = model.inputs(load_force=45e3)
    x0, z0 = model.initial_state(NOMINAL, u0)
    grid = np.linspace(0.0, 0.05, 6)
    held = _integrate("idas", model.dae_dict(), x0, z0, np.concatenate([NOMINAL.values, u0]), grid)
    assert np.max(np.abs(held - x0[:, None])) < 1e-6
    u1 = model.inputs(load_force=45e3, position_command=1e-3)
    pu = np.concatenate([NOMINAL.values, u1])
    grid = np.linspace(0.0, 0.1, 11)
    x_idas = _integrate("idas", model.dae_dict(), x0, z0, pu, grid)
    x_cvodes = _integrate("cvodes", model.ode_form(), x0, z0, pu, grid)
    k = model.state_index("x_rod")
    assert x_idas[k, -1] * model.state_scales[k] > 0.3e-3  # the rod moves towards the command
    for name in ("x_rod", "p1", "p2", "x_spool"):
        k = model.state_index(name)
        scale = np.max(np.abs(x_idas[k]))
        np.testing.assert_allclose(x_cvodes[k], x_idas[k], atol=1e-4 * scale, err_msg=name)


@pytest.mark.parametrize("seed", [0, 1])
def test_initial_state_converges_for_drawn_and_faulty_units(seed):
    # production draws with one severe fault each (Newton from the guess or the continuation from nominal)
    model = build_model(CONFIGS[1])
    unit = NOMINAL.draw(np.random.default_rng(seed))
    u = model.inputs(load_force=90e3, position_command=20e-3, supply_pressure=0.85 * 345e5, oil_temperature=290)
    for change in ({"h_leak": 40e-6}, {"fault_lvdt_short": 0.6}, {"fault_jet_pipe_distortion": 30e-6},
                   {"fault_magnet": 0.6, "fault_winding_short": 0.5}):
        params = unit.replace(change)
        x0, z0 = model.initial_state(params, u)
        assert np.max(np.abs(np.asarray(model.f_ode(x0, z0, u, params.values)))) < 1e-6
        assert model.outputs(x0, z0, u, params)["rod_position"] == pytest.approx(20e-3, abs=1e-9)


def test_default_estimated_parameters_exist_and_are_toleranced():
    model = build_model(CONFIGS[0])
    for name in model.default_estimated:
        assert NOMINAL.spec(name).sigma > 0


def test_spool_without_inertia_has_the_same_statics_and_close_dynamics():
    full, light = build_model(CONFIGS[0]), build_model(ModelConfig(standby=False, spool_inertia=False))
    assert light.x.numel() == full.x.numel() - 1 and light.alg_names == ("leak_flow", "spool_velocity")
    u0 = full.inputs(load_force=45e3)
    xf, zf = full.initial_state(NOMINAL, u0)
    xl, zl = light.initial_state(NOMINAL, u0)
    out_f, out_l = full.outputs(xf, zf, u0, NOMINAL), light.outputs(xl, zl, u0, NOMINAL)
    for name in ("p1", "p2", "spool_position", "coil_current_1", "leak_flow"):
        assert out_l[name] == pytest.approx(out_f[name], rel=1e-9, abs=1e-15)
    u1 = full.inputs(load_force=45e3, position_command=2e-3)
    grid = np.linspace(0.0, 0.1, 11)
    traj = [_integrate("idas", m.dae_dict(), x0, z0, np.concatenate([NOMINAL.values, u1]), grid)
            for m, x0, z0 in ((full, xf, zf), (light, xl, zl))]
    k_f, k_l = full.state_index("x_rod"), light.state_index("x_rod")
    np.testing.assert_allclose(traj[1][k_l], traj[0][k_f], atol=1e-3 * np.max(np.abs(traj[0][k_f])))


@pytest.mark.parametrize("config", [CONFIGS[1], ModelConfig(standby=False, spool_inertia=False)])
def test_unrolled_newton_ode_form_solves_the_algebraic_equations(config):
    model = build_model(config)
    z_of = ca.Function("z", [model.x, model.u, model.p], [model.solve_alg_unrolled(8)])
    rng = np.random.default_rng(4)
    u0 = model.inputs()
    x0, _ = model.initial_state(NOMINAL, u0)
    worst = 0.0
    for _ in range(200):
        params = NOMINAL.replace(h_leak=rng.uniform(2e-6, 70e-6))
        u = model.inputs(oil_temperature=rng.uniform(253.15, 373.15))
        x = x0.copy()
        for name in [n for n in model.state_names if n.endswith(("p1", "p2"))]:
            x[model.state_index(name)] = rng.uniform(0.5, 35.0)  # 5-350 bar (scaled by 1e7 Pa)
        for name in [n for n in model.state_names if n.endswith(("v_rod", "v_spool", "theta_jp"))]:
            x[model.state_index(name)] = rng.normal(0.0, 1.0)
        z = np.asarray(z_of(x, u, params.values)).ravel()
        worst = max(worst, float(np.max(np.abs(np.asarray(model.f_alg(x, z, u, params.values))))))
    assert worst < 1e-9
    pu = np.concatenate([NOMINAL.values, u0])
    sx, mx = model.ode_form(newton_steps=8), model.ode_form()
    f_sx = ca.Function("f", [sx["x"], sx["p"]], [sx["ode"]])
    f_mx = ca.Function("f", [mx["x"], mx["p"]], [mx["ode"]])
    np.testing.assert_allclose(np.asarray(f_sx(x0, pu)), np.asarray(f_mx(x0, pu)), rtol=1e-9, atol=1e-9)


def test_ode_form_is_differentiable_in_the_parameters():
    # d(dp1/dt)/d(h_leak) of the rootfinder ODE against a central difference: calibration needs this
    model = build_model(CONFIGS[0])
    form = model.ode_form()
    jac = ca.Function("j", [form["x"], form["p"]], [ca.jacobian(form["ode"], form["p"])])
    f = ca.Function("f", [form["x"], form["p"]], [form["ode"]])
    u0 = model.inputs(load_force=60e3)
    x0, _ = model.initial_state(NOMINAL, u0)
    pu = np.concatenate([NOMINAL.values, u0])
    k_p, k_h = model.state_index("p1"), NOMINAL.index("h_leak")
    analytic = float(np.asarray(jac(x0, pu))[k_p, k_h])
    dh = 1e-9
    hi, lo = pu.copy(), pu.copy()
    hi[k_h] += dh
    lo[k_h] -= dh
    numeric = (float(f(x0, hi)[k_p]) - float(f(x0, lo)[k_p])) / (2 * dh)
    assert analytic == pytest.approx(numeric, rel=1e-5)
    assert analytic < 0  # a larger gap leaks more out of the high-pressure chamber


def test_model_pickles_as_a_rebuild_of_its_structure():
    import pickle

    model = build_model(CONFIGS[2])
    assert pickle.loads(pickle.dumps(model)) is model  # same process: the cached build

"""The one parameter table of the EHSA model: nominal values, units, production tolerances, bounds, sources.

A 5000 psi (345 bar) primary flight-control electro-hydraulic servo-actuator of a wide-body aircraft, with a
two-stage jet-pipe servo-valve, a mode valve and a stand-by twin on the same surface (seed, Actuators 2021, 10,
215, section 2 and 3.1). Values are SI inside (`value`, `sigma`, `lower`, `upper` all in `unit`); `eng_unit` is
the unit the TOML files, tables and plots use.

`sigma` is the 1-sigma production tolerance used to draw fleets (seed section 4: "modifiers selected from normal
random distributions representative of the expected production tolerances") and to regularise calibration; it is
0 for fixed design constants, environment values and fault severities. Fault modes are parameters whose value 0
is the healthy unit (seed Table 1 plus the coil short of Eq. 1); internal leakage is the seal gap `h_leak`.

Health parameters (faults, seal gap) exist once per unit: the plain names belong to EHSA A (the unit under test,
active in the normal configuration, whose signals carry the bench channel names) and the `b_`-prefixed names to
EHSA B (the twin, in stand-by in the normal configuration). All other parameters are the design shared by both
units (same part number).

Sources: "seed Eq. N" is the seed paper; Merritt = H. E. Merritt, Hydraulic Control Systems, Wiley 1967;
Urata = E. Urata, "Study of magnetic circuits for servovalve torque motors", Bull. JFPS 2000 / JSME 1969;
McCloy & Martin = Control of Fluid Power, 2nd ed., 1980; Borutzky = W. Borutzky, B. Barnard, J. Thoma,
"An orifice flow model for laminar and turbulent conditions", Simul. Model. Pract. Theory 10 (2002);
ASTM D341 (Walther viscosity-temperature chart); MIL-PRF-83282D (fluid). "plausible estimate: ..." says why.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bench_data.atomic import write_text_atomic
from bench_data.errors import BadInputError
from bench_data.units import convert, convert_difference, parse_quantity


@dataclass(frozen=True)
class Parameter:
    """One model parameter. `value`, `sigma`, `lower`, `upper` are in the SI `unit` (pint spelling)."""

    name: str
    value: float
    unit: str
    eng_unit: str
    sigma: float
    lower: float
    upper: float
    group: str
    source: str
    description: str

    def with_value(self, value: float) -> Parameter:
        return Parameter(self.name, float(value), self.unit, self.eng_unit, self.sigma, self.lower, self.upper,
                         self.group, self.source, self.description)


# ----------------------------------------------------------------------------------------------------------
# The table.
# ----------------------------------------------------------------------------------------------------------

PLAUSIBLE = "plausible estimate: "
INF = math.inf


def _p(name, value, unit, eng_unit, sigma, lower, upper, group, source, description) -> Parameter:
    return Parameter(name, float(value), unit, eng_unit, float(sigma), float(lower), float(upper), group, source,
                     description)


def _health(prefix: str, unit_label: str) -> list[Parameter]:
    """Fault severities and the seal gap of one EHSA (0 = healthy for every fault)."""
    return [
        _p(f"{prefix}h_leak", 7.2e-6, "m", "um", 0.5e-6, 1.0e-6, 80e-6, "leakage",
           PLAUSIBLE + "gap giving ~0.1 L/min at 270 bar and 40 degC through Eq. 5 (healthy piston seal, "
           "0.05-0.2 L/min class); see leakage.gap_for_leak_flow; 3.03 L/min at 270 bar (seed detection "
           "level) is ~23 um", f"piston-seal leakage gap height h_leak of Eq. 5 ({unit_label})"),
        _p(f"{prefix}fault_feedback_spring", 0.0, "dimensionless", "dimensionless", 0, 0.0, 0.9, "fault",
           "seed Table 1 (f_SVfb)", f"fractional loss of feedback-spring stiffness k_fb ({unit_label})"),
        _p(f"{prefix}fault_magnet", 0.0, "dimensionless", "dimensionless", 0, 0.0, 0.9, "fault",
           "seed section 3.1 / Table 1 (f_SVtm)",
           f"fractional loss of the permanent-magnet flux PhiP of the torque motor ({unit_label})"),
        _p(f"{prefix}fault_jet_pipe_distortion", 0.0, "m", "um", 0, -60e-6, 60e-6, "fault",
           "seed Eq. 2 (ydist) / Table 1 (f_SVjpd)",
           f"offset y_dist of the jet-pipe discharge orifice from anchor strain, signed ({unit_label})"),
        _p(f"{prefix}fault_jet_pipe_blockage", 0.0, "dimensionless", "dimensionless", 0, 0.0, 0.95, "fault",
           "seed Table 1 (f_SVjpo)", "fractional loss of the jet flow area (clogged jet-pipe channel or nozzle): "
           f"reduces jet flow and receiver pressure recovery ({unit_label})"),
        _p(f"{prefix}fault_lvdt_short", 0.0, "dimensionless", "dimensionless", 0, 0.0, 0.9, "fault",
           "seed Table 1 (f_LVDT)",
           f"winding-short fraction of secondary winding 1 of the rod LVDT ({unit_label})"),
        _p(f"{prefix}fault_winding_short", 0.0, "dimensionless", "dimensionless", 0, 0.0, 0.9, "fault",
           "seed Eq. 1 (Ws)", f"short fraction Ws of torque-motor coil 1 (R1 = Rs(1-Ws), N1 = N(1-Ws)) "
           f"({unit_label})"),
        _p(f"{prefix}fault_bypass_blockage", 0.0, "dimensionless", "dimensionless", 0, 0.0, 0.99, "fault",
           "seed Table 1 (f_HAsb)", "fractional loss of the stand-by damping-orifice area (acts while this unit "
           f"is in by-pass) ({unit_label})"),
    ]


def _design() -> list[Parameter]:
    M = "Merritt 1967"
    return [
        # --- fluid: MIL-PRF-83282 -----------------------------------------------------------------------------
        _p("oil_density_ref", 845.0, "kg/m^3", "kg/m^3", 3.0, 800, 900, "fluid",
           "MIL-PRF-83282D typical data sheet", "oil density at the reference temperature"),
        _p("oil_temperature_ref", 313.15, "K", "degC", 0, 273.15, 373.15, "fluid",
           "ISO 3448 reference", "reference temperature of density and bulk modulus (40 degC)"),
        _p("oil_thermal_expansion", 7.0e-4, "1/K", "1/K", 0.3e-4, 5e-4, 9e-4, "fluid",
           "typical for synthetic hydrocarbon fluids", "volumetric thermal expansion coefficient"),
        _p("oil_viscosity_40C", 14.3e-6, "m^2/s", "cSt", 0.3e-6, 13e-6, 16e-6, "fluid",
           "MIL-PRF-83282D (min 14.0 cSt at 40 degC), typical data sheet", "kinematic viscosity at 40 degC"),
        _p("oil_viscosity_100C", 3.57e-6, "m^2/s", "cSt", 0.08e-6, 3.3e-6, 3.9e-6, "fluid",
           "MIL-PRF-83282D (min 3.45 cSt at 100 degC), typical data sheet", "kinematic viscosity at 100 degC"),
        _p("bulk_modulus_ref", 1.45e9, "Pa", "GPa", 0.05e9, 1.1e9, 1.8e9, "fluid",
           PLAUSIBLE + "isentropic tangent modulus of MIL-PRF-83282 at 40 degC and 0 bar (1.4-1.6 GPa)",
           "liquid bulk modulus at reference temperature and atmospheric pressure"),
        _p("bulk_modulus_pressure_slope", 6.0, "dimensionless", "dimensionless", 0.5, 3, 11, "fluid",
           "Tait-type slope dbeta/dp of mineral/synthetic oils (5-11)", "pressure slope of the liquid modulus"),
        _p("bulk_modulus_temperature_coeff", 4.5e-3, "1/K", "1/K", 0.5e-3, 2e-3, 8e-3, "fluid",
           "typical -0.4..-0.6 %/K for hydraulic oils", "relative loss of bulk modulus per kelvin"),
        _p("air_fraction", 0.002, "dimensionless", "%", 0.001, 0.0, 0.05, "fluid",
           PLAUSIBLE + "well-bled aircraft system, entrained air by volume at atmospheric pressure",
           "entrained air volume fraction at atmospheric pressure"),
        _p("air_polytropic_index", 1.4, "dimensionless", "dimensionless", 0, 1.0, 1.4, "fluid",
           "adiabatic air (fast compressions)", "polytropic index of the entrained air"),
        _p("atmospheric_pressure", 101325.0, "Pa", "bar", 0, 50e3, 110e3, "fluid", "ISA sea level",
           "ambient (absolute) pressure"),
        # --- servo-valve first stage: coils and torque motor -----------------------------------------------
        _p("coil_resistance", 200.0, "ohm", "ohm", 4.0, 100, 400, "servovalve",
           PLAUSIBLE + "aerospace torque-motor coil, 10 mA rated", "resistance Rs of each coil (Eq. 1)"),
        _p("coil_inductance", 0.10, "H", "mH", 0.005, 0.02, 0.5, "servovalve",
           PLAUSIBLE + "L/R = 0.5 ms", "inductance Ls of each coil (Eq. 1)"),
        _p("coil_turns", 3000.0, "dimensionless", "dimensionless", 0, 1000, 10000, "servovalve",
           PLAUSIBLE + "Kt ~ 5 N m/A, 0.38 mm spool stroke at 2 x 10 mA with the gaps below",
           "turns N of each coil"),
        _p("amplifier_voltage_limit", 10.0, "V", "V", 0, 1, 30, "controller",
           PLAUSIBLE + "servo-amplifier output stage", "saturation of the coil supply voltage VS"),
        _p("torque_motor_arm", 8.0e-3, "m", "mm", 0.02e-3, 4e-3, 15e-3, "servovalve", "Urata; " + M + " 5.8",
           "armature half-length a (pivot to air gap)"),
        _p("torque_motor_air_gap", 0.30e-3, "m", "mm", 0.005e-3, 0.15e-3, 0.5e-3, "servovalve",
           "Urata; " + M + " 5.8", "neutral length g of each of the four air gaps"),
        _p("torque_motor_gap_area", 30e-6, "m^2", "mm^2", 0.3e-6, 10e-6, 60e-6, "servovalve",
           "Urata; " + M + " 5.8", "pole-face area A_g of each air gap"),
        _p("magnet_flux", 3.0e-5, "Wb", "uWb", 0.6e-6, 1.0e-5, 6.0e-5, "servovalve",
           PLAUSIBLE + "~1 T polarising flux density in the gaps", "polarising flux PhiP per air gap at neutral"),
        _p("jet_pipe_inertia", 1.5e-6, "kg*m^2", "kg*m^2", 0.05e-6, 0.5e-6, 5e-6, "servovalve",
           PLAUSIBLE + "armature + jet pipe, gives a first-stage mode of several hundred Hz",
           "moment of inertia I_jp of armature and jet pipe about the pivot (Eq. 2)"),
        _p("jet_pipe_anchor_stiffness", 31.0, "N*m/rad", "N*m/rad", 0.5, 25, 50, "servovalve",
           PLAUSIBLE + "net first-stage stiffness k_jp - Km + l^2 k_fb ~ 14 N m/rad (Km ~ 20 N m/rad): "
           "nozzle travel ~ jet radius at rated torque",
           "anchor (flexure tube) torsional stiffness k_jp (Eq. 2)"),
        _p("jet_pipe_damping", 2.8e-3, "N*m*s/rad", "N*m*s/rad", 0.3e-3, 0.2e-3, 2e-2, "servovalve",
           PLAUSIBLE + "damping ratio ~0.3 of the first-stage mode", "anchor damping c_jp (Eq. 2)"),
        _p("jet_pipe_length", 15e-3, "m", "mm", 0.05e-3, 8e-3, 25e-3, "servovalve",
           PLAUSIBLE + "pivot-to-nozzle length; the feedback spring acts at the nozzle",
           "lever l_jp from pivot to nozzle (y_jp = l_jp * theta)"),
        _p("jet_radius", 0.10e-3, "m", "mm", 0.002e-3, 0.05e-3, 0.2e-3, "servovalve",
           PLAUSIBLE + "0.2 mm nozzle, ~0.5 L/min first-stage flow at 345 bar",
           "jet (nozzle) radius, also the receiver half-width"),
        _p("jet_discharge_coefficient", 0.9, "dimensionless", "dimensionless", 0.02, 0.6, 1.0, "servovalve",
           "well-rounded nozzle", "nozzle discharge coefficient"),
        _p("jet_pressure_recovery", 0.8, "dimensionless", "dimensionless", 0.02, 0.5, 0.95, "servovalve",
           PLAUSIBLE + "blocked-receiver recovery of jet-pipe amplifiers (0.7-0.9)",
           "fraction of (ps - pr) recovered in a fully covered, blocked receiver"),
        _p("receiver_flow_fraction", 0.5, "dimensionless", "dimensionless", 0.02, 0.1, 0.6, "servovalve",
           PLAUSIBLE + "receiver flow at zero back-pressure as a fraction of jet flow",
           "sets the receiver source resistance R = eta*(ps-pr)/(fraction*Q_jet)"),
        _p("feedback_spring_stiffness", 1.7e4, "N/m", "N/mm", 300, 8e3, 4e4, "servovalve",
           PLAUSIBLE + "with the receiver gain gives a spool bandwidth ~100-200 Hz",
           "feedback-spring stiffness k_fb between nozzle and spool (Eqs. 2-3)"),
        # --- servo-valve second stage ------------------------------------------------------------------------
        _p("spool_mass", 0.008, "kg", "g", 0.0002, 0.003, 0.03, "servovalve", PLAUSIBLE + "3.5 mm steel spool",
           "spool mass m_s (Eq. 3)"),
        _p("spool_end_area", 9.6e-6, "m^2", "mm^2", 0.05e-6, 3e-6, 6e-5, "servovalve",
           "3.5 mm spool diameter; with the receiver flow gives ~110 Hz spool bandwidth",
           "spool end (control-chamber) area A_s (Eq. 3)"),
        _p("spool_viscous_damping", 2.0, "N*s/m", "N*s/m", 0.2, 0.1, 50, "servovalve",
           PLAUSIBLE + "shear in the spool/sleeve clearance", "spool viscous damping c (Eq. 3)"),
        _p("spool_stroke", 0.5e-3, "m", "mm", 0, 0.2e-3, 2e-3, "servovalve", PLAUSIBLE + "sleeve end stops",
           "spool travel to its end stops (smooth stops, 1 N/um)"),
        _p("spool_coulomb_friction", 0.3, "N", "N", 0.05, 0.0, 3.0, "servovalve",
           PLAUSIBLE + "well-lapped spool", "spool Coulomb friction F_fr,s (Eq. 3)"),
        _p("spool_port_width", 11.8e-3, "m", "mm", 0.05e-3, 5e-3, 19e-3, "servovalve",
           "sized for the rated flow: 15 L/min at 70 bar valve drop (35 bar per land) at 0.38 mm opening",
           "area gradient w of each metering land"),
        _p("spool_underlap", 0.5e-6, "m", "um", 1.0e-6, -10e-6, 10e-6, "servovalve",
           PLAUSIBLE + "critically centred spool, +-1 um grinding tolerance",
           "underlap of each metering land (negative = overlap)"),
        _p("spool_radial_clearance", 2.0e-6, "m", "um", 0.3e-6, 0.5e-6, 6e-6, "servovalve",
           M + " 5.3 (practical critical-centre valve, 2-5 um)", "radial clearance r_c between spool and sleeve"),
        _p("valve_discharge_coefficient", 0.61, "dimensionless", "dimensionless", 0.01, 0.5, 0.75, "servovalve",
           M + " 5.2 (sharp-edged turbulent orifice)", "turbulent-limit discharge coefficient Cd_inf of lands"),
        _p("valve_critical_flow_number", 100.0, "dimensionless", "dimensionless", 10, 10, 1000, "servovalve",
           "Borutzky 2002; McCloy & Martin 1980 (Re_crit of spool orifices ~ 100)",
           "critical flow number of Cd = Cd_inf*tanh(2*lambda/lambda_crit)"),
        _p("flow_force_jet_angle", 1.204, "rad", "deg", 0, 1.0, 1.4, "servovalve", M + " 5.5 (69 deg vena "
           "contracta angle)", "jet angle theta_i of the steady flow force F_f = sum rho Q_i v_i cos(theta_i)"),
        # --- actuator ----------------------------------------------------------------------------------------
        _p("piston_area_extend", 45.0e-4, "m^2", "cm^2", 0.02e-4, 30e-4, 60e-4, "actuator",
           PLAUSIBLE + "stall force ~155 kN at 345 bar", "thrust area A_c,1 of chamber 1 (extension, Eq. 4)"),
        _p("piston_area_retract", 38.0e-4, "m^2", "cm^2", 0.02e-4, 25e-4, 55e-4, "actuator",
           PLAUSIBLE + "30 mm rod", "thrust area A_c,2 of chamber 2 (retraction, Eq. 4)"),
        _p("stroke_half", 40e-3, "m", "mm", 0, 10e-3, 100e-3, "actuator", PLAUSIBLE + "+-40 mm stroke",
           "half stroke (rod travel from mid-stroke to each end stop)"),
        _p("dead_volume_1", 6.0e-5, "m^3", "cm^3", 3e-6, 1e-5, 2e-4, "actuator",
           PLAUSIBLE + "manifold, mode-valve and transfer passages", "chamber-1 volume at its end of stroke"),
        _p("dead_volume_2", 6.0e-5, "m^3", "cm^3", 3e-6, 1e-5, 2e-4, "actuator",
           PLAUSIBLE + "manifold, mode-valve and transfer passages", "chamber-2 volume at its end of stroke"),
        _p("rod_mass", 12.0, "kg", "kg", 0.2, 3, 40, "actuator", PLAUSIBLE + "piston, rod and rod-end",
           "rod mass m (Eq. 4; the surface or bench mass is the separate load body)"),
        _p("cylinder_mass", 25.0, "kg", "kg", 0.3, 5, 60, "actuator", PLAUSIBLE, "cylinder mass m_c (Eq. 4)"),
        _p("attachment_stiffness", 1.5e8, "N/m", "kN/mm", 1.0e7, 2e7, 1e9, "actuator",
           PLAUSIBLE + "airframe-side spherical joint and backup structure", "airframe attachment k_s (Eq. 4)"),
        _p("attachment_damping", 3.0e4, "N*s/m", "N*s/m", 3.0e3, 1e3, 3e5, "actuator",
           PLAUSIBLE + "structural damping ratio ~0.1", "airframe attachment c_s (Eq. 4)"),
        _p("actuator_viscous_friction", 2.0e3, "N*s/m", "N*s/m", 200, 0, 2e4, "friction",
           PLAUSIBLE + "seal and rod-guide shear", "viscous friction coefficient gamma (Eq. 4)"),
        _p("end_stop_stiffness", 1.0e9, "N/m", "kN/mm", 0, 1e7, 1e10, "actuator",
           PLAUSIBLE + "steel end stop", "stiffness of the smooth stroke end stops"),
        # --- seal friction (Stribeck, pressure dependent; seed ref. [18]) ------------------------------------
        _p("seal_coulomb_friction", 300.0, "N", "N", 30, 0, 3000, "friction",
           PLAUSIBLE + "~0.5-1 % of stall force in total with the pressure term",
           "Coulomb seal friction at zero chamber pressure"),
        _p("seal_friction_pressure_coeff", 1.0e-5, "N/Pa", "N/bar", 1.0e-6, 0, 1e-4, "friction",
           PLAUSIBLE + "pressure-energised piston and rod seals: +100 N per 100 bar of (p1+p2)",
           "rise of Coulomb friction per pascal of (p1 + p2)"),
        _p("seal_stribeck_ratio", 1.3, "dimensionless", "dimensionless", 0.05, 1.0, 3.0, "friction",
           "typical breakaway/Coulomb ratio of PTFE seals", "static (breakaway) to Coulomb friction ratio"),
        _p("seal_stribeck_velocity", 5.0e-3, "m/s", "mm/s", 0.5e-3, 1e-4, 5e-2, "friction",
           "typical for hydraulic seals (1-10 mm/s)", "Stribeck velocity"),
        _p("friction_smoothing_velocity", 2.0e-3, "m/s", "mm/s", 0, 1e-5, 1e-2, "friction",
           "numerical: width of tanh(v/v_eps) replacing sign(v); keeps the DAE smooth",
           "smoothing velocity of the Coulomb friction sign"),
        # --- internal leakage (Eqs. 5-7) ---------------------------------------------------------------------
        _p("leak_length", 6.0e-3, "m", "mm", 0.1e-3, 1e-3, 20e-3, "leakage", PLAUSIBLE + "seal land length",
           "length L_leak of the leakage path (Eq. 5)"),
        _p("leak_width", 0.238, "m", "mm", 0.5e-3, 0.1, 0.4, "leakage", "pi * bore diameter (75.7 mm bore)",
           "width w_leak of the leakage path (Eqs. 5, 7)"),
        _p("leak_conformity", 0.6, "dimensionless", "dimensionless", 0.03, 0.1, 1.0, "leakage",
           "seed Eq. 5 (k_c); " + PLAUSIBLE + "value", "conformity coefficient k_c of the percolation channels"),
        _p("seal_permeability_resistance", 5.0e10, "Pa*s/m^3", "bar*min/L", 5.0e9, 0, 1e12, "leakage",
           "seed Eq. 5 (R_p); " + PLAUSIBLE + "small next to the gap resistance", "seal permeability R_p"),
        _p("leak_cd_coefficient", 0.22, "dimensionless", "dimensionless", 0, 0.1, 0.4, "leakage", "seed Eq. 6",
           "coefficient of Cd = 0.22 sqrt(ln(1+Re))"),
        _p("leak_cd_reynolds_max", 5000.0, "dimensionless", "dimensionless", 0, 1000, 1e5, "leakage",
           "seed Eq. 6 validity (Re < 5000)", "Reynolds number above which Cd of Eq. 6 is held constant"),
        # --- seal wear (Archard) -----------------------------------------------------------------------------
        _p("archard_wear_coefficient", 1.7e-9, "dimensionless", "dimensionless", 0, 0, 1e-5, "leakage",
           "Archard 1953; " + PLAUSIBLE + "tuned so the gap reaches the 3.03 L/min level after ~5000 h of "
           "typical flight-control activity", "dimensionless Archard wear coefficient k"),
        _p("seal_hardness", 3.0e7, "Pa", "MPa", 0, 5e6, 2e8, "leakage", "PTFE-bronze seal material",
           "indentation hardness H of the wearing seal material"),
        _p("seal_contact_pressure_preload", 5.0e6, "Pa", "MPa", 5e5, 0, 3e7, "leakage",
           PLAUSIBLE + "elastomer energiser preload", "seal contact pressure at zero pressure drop"),
        _p("seal_pressure_energisation", 0.5, "dimensionless", "dimensionless", 0.05, 0, 1.5, "leakage",
           PLAUSIBLE + "fraction of |p1 - p2| added to the contact pressure",
           "rise of seal contact pressure per unit pressure drop"),
        # --- mode valve and stand-by damping -----------------------------------------------------------------
        _p("mode_valve_stroke", 3.0e-3, "m", "mm", 0, 1e-3, 6e-3, "standby", PLAUSIBLE,
           "mode-valve spool stroke (by-pass at 0, active at full stroke)"),
        _p("mode_valve_time_constant", 0.02, "s", "ms", 0.002, 0.002, 0.2, "standby",
           PLAUSIBLE + "solenoid pilot and spool", "time constant of the mode-valve spool"),
        _p("damping_orifice_area", 3.15e-6, "m^2", "mm^2", 0.05e-6, 0.3e-6, 3e-5, "standby",
           PLAUSIBLE + "2 mm orifice: ~20 kN at 50 mm/s for flutter damping",
           "area of each calibrated by-pass damping orifice (chamber -> return gallery)"),
        _p("damping_orifice_cd", 0.7, "dimensionless", "dimensionless", 0.02, 0.5, 0.9, "standby",
           "short calibrated orifice", "discharge coefficient of the damping orifice (turbulent efflux)"),
        _p("anti_cavitation_valve_area", 2.0e-5, "m^2", "mm^2", 0, 2e-6, 1e-4, "standby",
           PLAUSIBLE + "5 mm poppet", "open area of each anti-cavitation check valve (return -> chamber)"),
        # --- bench restrictor --------------------------------------------------------------------------------
        _p("restrictor_cd", 0.61, "dimensionless", "dimensionless", 0, 0.4, 0.9, "sensor",
           "sharp-edged needle restrictor", "discharge coefficient of the bench leakage restrictor"),
        # --- controller and sensors --------------------------------------------------------------------------
        _p("controller_kp", 2.0, "A/m", "mA/mm", 0, 0.01, 20, "controller",
           PLAUSIBLE + "-3 dB position bandwidth ~3 Hz (1 mm sine, no load) with ~14 m/s/A velocity gain",
           "proportional gain of the PI position law (per lane)"),
        _p("controller_ki", 1.5, "A/(m*s)", "mA/(mm*s)", 0, 0, 200, "controller", PLAUSIBLE,
           "integral gain of the PI position law"),
        _p("controller_deadband", 0.05e-3, "m", "mm", 0, 0, 1e-3, "controller", "seed section 2; " + PLAUSIBLE,
           "half-width of the position-error dead-band"),
        _p("controller_integration_window", 0.5e-3, "m", "mm", 0, 1e-5, 0.1, "controller",
           PLAUSIBLE + "conditional integration: the integrator works on position errors below ~0.5 mm",
           "error scale e_w of the integration weight 1/(1 + (e/e_w)^2) (anti-wind-up during slews)"),
        _p("controller_antiwindup_gain", 50.0, "1/s", "1/s", 0, 0, 1e4, "controller", "integral clamp",
           "rate at which an integral beyond the current limit is pulled back (anti-wind-up clamp)"),
        _p("controller_reset_time", 0.05, "s", "s", 0, 1e-3, 10, "controller", PLAUSIBLE,
           "bleed time of the integrator while the unit is in stand-by"),
        _p("current_limit", 10.0e-3, "A", "mA", 0, 1e-3, 0.1, "controller", "rated coil current (8-10 mA)",
           "saturation of the demanded current per lane"),
        _p("lvdt_full_scale", 50e-3, "m", "mm", 0, 10e-3, 0.2, "sensor", PLAUSIBLE,
           "rod LVDT displacement at which one secondary carries the whole sum voltage"),
        _p("lvdt_sum_voltage", 7.0, "V", "V", 0.05, 1, 20, "sensor", PLAUSIBLE + "ratiometric LVDT",
           "sum V1 + V2 of the rod LVDT secondary voltages (RMS)"),
        # --- load: bench and surface -------------------------------------------------------------------------
        _p("bench_mass", 1800.0, "kg", "kg", 0, 10, 1e4, "surface", "seed section 3.2 (equivalent translating "
           "mass of the surface inertia); surface_inertia / horn_radius^2", "bench equivalent mass"),
        _p("bench_damping", 2.0e3, "N*s/m", "N*s/m", 0, 0, 1e5, "surface", PLAUSIBLE + "bench guides",
           "viscous damping of the bench mass"),
        _p("link_stiffness", 8.0e7, "N/m", "kN/mm", 5e6, 1e7, 5e8, "surface",
           PLAUSIBLE + "rod-end joint and horn/bench fixture", "stiffness between rod end and load body"),
        _p("link_damping", 3.0e4, "N*s/m", "N*s/m", 3e3, 0, 3e5, "surface",
           PLAUSIBLE + "damping ratio ~0.05 of the load-body mode",
           "damping between rod end and load body"),
        _p("surface_inertia", 40.0, "kg*m^2", "kg*m^2", 0, 1, 500, "surface",
           PLAUSIBLE + "wide-body aileron/elevator panel", "surface moment of inertia about its hinge line"),
        _p("surface_damping", 50.0, "N*m*s/rad", "N*m*s/rad", 0, 0, 1e4, "surface", PLAUSIBLE,
           "hinge-bearing viscous damping"),
        _p("horn_radius", 0.15, "m", "mm", 0, 0.05, 0.5, "surface", PLAUSIBLE,
           "actuator lever arm about the hinge line (surface angle = load position / horn radius)"),
        _p("surface_area", 4.0, "m^2", "m^2", 0, 0.5, 30, "surface",
           PLAUSIBLE + "one aileron panel; with the chord and Ch_delta, ~60 % of the stall force at full "
           "deflection and q = 30 kPa", "surface planform area S"),
        _p("surface_chord", 0.8, "m", "m", 0, 0.2, 4, "surface", PLAUSIBLE,
           "surface mean chord aft of the hinge c"),
        _p("hinge_moment_coeff_0", 0.0, "dimensionless", "dimensionless", 0, -0.2, 0.2, "surface",
           "symmetric section", "hinge-moment coefficient at zero angle and deflection"),
        _p("hinge_moment_coeff_alpha", -0.25, "1/rad", "1/rad", 0, -1, 0.5, "surface",
           "ESDU 89009-type plain flap, " + PLAUSIBLE, "hinge-moment slope with angle of attack"),
        _p("hinge_moment_coeff_delta", -0.55, "1/rad", "1/rad", 0, -1.5, 0.5, "surface",
           "ESDU 89009-type plain flap, " + PLAUSIBLE, "hinge-moment slope with surface deflection"),
    ]


# ----------------------------------------------------------------------------------------------------------
# ParameterSet
# ----------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ParameterSet:
    """An immutable ordered table of Parameters (the order is the order of the model's `p` vector)."""

    parameters: tuple[Parameter, ...]
    _index: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        index = {par.name: i for i, par in enumerate(self.parameters)}
        if len(index) != len(self.parameters):
            raise ValueError("duplicate parameter names")
        object.__setattr__(self, "_index", index)

    # construction --------------------------------------------------------------------------------------------
    @classmethod
    def nominal(cls) -> ParameterSet:
        """The nominal healthy unit (all faults 0)."""
        return _NOMINAL

    # access --------------------------------------------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        return tuple(par.name for par in self.parameters)

    @property
    def values(self) -> np.ndarray:
        return np.array([par.value for par in self.parameters], dtype=float)

    def __getitem__(self, name: str) -> float:
        return self.spec(name).value

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def __len__(self) -> int:
        return len(self.parameters)

    def __iter__(self):
        return iter(self.parameters)

    def spec(self, name: str) -> Parameter:
        """The full Parameter record; unknown name -> BadInputError."""
        try:
            return self.parameters[self._index[name]]
        except KeyError:
            raise BadInputError(name, "unknown parameter (see workbench.model.parameters)") from None

    def index(self, name: str) -> int:
        self.spec(name)
        return self._index[name]

    def as_dict(self) -> dict[str, float]:
        return {par.name: par.value for par in self.parameters}

    def group(self, group: str) -> tuple[str, ...]:
        return tuple(par.name for par in self.parameters if par.group == group)

    # derived sets --------------------------------------------------------------------------------------------
    def replace(self, values: Mapping[str, float] | None = None, /, **kwargs: float) -> ParameterSet:
        """A copy with some values replaced (SI). Unknown name, non-finite or out-of-bounds -> BadInputError."""
        updates = {**(values or {}), **kwargs}
        pars = list(self.parameters)
        for name, value in updates.items():
            spec = self.spec(name)
            v = float(value)
            if not math.isfinite(v):
                raise BadInputError(name, f"value {value!r} is not finite")
            if not spec.lower <= v <= spec.upper:
                raise BadInputError(name, f"value {v:g} {spec.unit} outside its bounds "
                                          f"[{spec.lower:g}, {spec.upper:g}] {spec.unit}")
            pars[self._index[name]] = spec.with_value(v)
        return ParameterSet(tuple(pars))

    def with_values(self, values: Iterable[float]) -> ParameterSet:
        """A copy with the whole value vector replaced (model order), e.g. from an optimiser (no bound check)."""
        arr = np.asarray(list(values), dtype=float)
        if arr.shape != (len(self),):
            raise BadInputError("values", f"expected {len(self)} values, got shape {arr.shape}")
        return ParameterSet(tuple(par.with_value(v) for par, v in zip(self.parameters, arr, strict=True)))

    def draw(self, rng: np.random.Generator, names: Iterable[str] | None = None) -> ParameterSet:
        """One production unit: value + sigma * N(0, 1) for every toleranced parameter (in `names` if given),
        clipped to the bounds. Parameters with sigma = 0 (faults, environment, fixed design) are unchanged; the
        draw order is the table order so the same seed gives the same unit."""
        chosen = set(self.names if names is None else names)
        for name in chosen:
            self.spec(name)
        normals = rng.standard_normal(len(self))
        pars = []
        for par, n in zip(self.parameters, normals, strict=True):
            if par.name in chosen and par.sigma > 0:
                par = par.with_value(min(max(par.value + par.sigma * n, par.lower), par.upper))
            pars.append(par)
        return ParameterSet(tuple(pars))

    def eng_table(self) -> list[dict[str, object]]:
        """Rows for tables and reports: name, group, value and sigma in engineering units, unit, bounds, source,
        description."""
        rows = []
        for par in self.parameters:
            rows.append({
                "name": par.name, "group": par.group, "value": convert(par.value, par.unit, par.eng_unit),
                "sigma": convert_difference(par.sigma, par.unit, par.eng_unit), "unit": par.eng_unit,
                "lower": convert(par.lower, par.unit, par.eng_unit) if math.isfinite(par.lower) else par.lower,
                "upper": convert(par.upper, par.unit, par.eng_unit) if math.isfinite(par.upper) else par.upper,
                "source": par.source, "description": par.description,
            })
        return rows

    # TOML in engineering units -------------------------------------------------------------------------------
    def eng_value(self, name: str) -> float:
        spec = self.spec(name)
        return convert(spec.value, spec.unit, spec.eng_unit)

    def to_toml(self, path: str | Path) -> None:
        """Write every value in engineering units, one `name = "<value> <unit>"` line each, grouped."""
        lines = ["# EHSA model parameters (engineering units). Written by workbench.model.parameters.", ""]
        last_group = None
        lines.append("[parameters]")
        for par in self.parameters:
            if par.group != last_group:
                lines.append(f"# --- {par.group}")
                last_group = par.group
            eng = convert(par.value, par.unit, par.eng_unit)
            unit = "" if par.eng_unit == "dimensionless" else f" {par.eng_unit}"
            lines.append(f'{par.name} = "{eng:.15g}{unit}"  # {par.description}')
        path = Path(path)
        write_text_atomic(path, "\n".join(lines) + "\n")

    @classmethod
    def from_toml(cls, path: str | Path, base: ParameterSet | None = None) -> ParameterSet:
        """Read `[parameters]` (values with units, e.g. "345 bar"); names not given keep `base` (nominal)."""
        from bench_data.tomlfile import read_toml

        path = Path(path)
        data = read_toml(path, what="parameter")
        table = data.get("parameters", data)
        if not isinstance(table, dict):
            raise BadInputError(f"{path}: parameters", "expected a table of name = \"value unit\"")
        base = base or cls.nominal()
        values = {}
        for name, text in table.items():
            if name not in base:
                raise BadInputError(f"{path}: {name}", "unknown parameter")
            values[name] = parse_quantity(text, base.spec(name).unit, f"{path}: {name}")
        try:
            return base.replace(values)
        except BadInputError as exc:
            raise BadInputError(f"{path}: {exc.where}", exc.what) from None


def _geometry() -> list[Parameter]:
    """Geometry that only the consistency checks read (workbench.model.consistency). Last in the table, so that
    adding them left every earlier parameter's production draw (ParameterSet.draw) unchanged."""
    return [
        _p("spool_diameter", 3.9e-3, "m", "mm", 0, 2e-3, 8e-3, "servovalve",
           "the metering lands' diameter: circumference 12.3 mm, so the 11.8 mm ports (rated flow) cover 96 % of "
           "it (a full-annulus port is the limit); the spool ends are a 3.5 mm pilot diameter (spool_end_area), "
           "a stepped spool, which keeps the control chambers' area and so the spool's dynamics",
           "diameter of the servo-valve spool's metering lands"),
    ]


_NOMINAL = ParameterSet(tuple(_design() + _health("", "EHSA A") + _health("b_", "EHSA B") + _geometry()))

#: Names of the fault parameters of EHSA A (0 = healthy), in table order.
FAULT_NAMES: tuple[str, ...] = tuple(n for n in _NOMINAL.group("fault") if not n.startswith("b_"))

#: Parameters calibrated against bench runs by default: production-toleranced, unit-to-unit different, and each
#: with an effect on the bench channels that the others do not mimic. Chosen by a forward selection over all 58
#: toleranced parameters the bench configuration uses, on the closed-loop sensitivities of the reference
#: campaign, keeping at each step the parameter that most reduced the estimates' spread *including* the spread
#: that the parameters left at nominal carry in (docs/IDENTIFIABILITY.md): servo-valve gain (magnet, feedback
#: spring), null and leakage (under-lap, radial clearance), flow gain (Cd), oil stiffness (bulk modulus), the
#: rod-to-load link, spool friction and the seal gap. The first-stage anchor stiffness, the pressure recovery,
#: the entrained air and the actuator friction terms were left out: the bench sequence sees them only in
#: combinations with the chosen ones (spreads of 4-30 tolerances when estimated with them).
DEFAULT_ESTIMATED: tuple[str, ...] = (
    "magnet_flux", "feedback_spring_stiffness", "spool_underlap", "spool_radial_clearance",
    "valve_discharge_coefficient", "bulk_modulus_ref", "link_stiffness", "link_damping", "spool_coulomb_friction",
    "h_leak",
)


def fault_parameter(name: str, base: ParameterSet) -> str:
    """The parameter behind a fault name: 'magnet', 'fault_magnet', 'leakage'/'h_leak' (seal gap of EHSA A).

    An unknown name is a `BadInputError` naming `fault <name>` and listing the known faults.
    """
    aliases = {"leakage": "h_leak", "internal_leakage": "h_leak", "h_leak": "h_leak"}
    for candidate in (aliases.get(name), name, f"fault_{name}"):
        if candidate and (candidate in FAULT_NAMES or candidate == "h_leak") and candidate in base:
            return candidate
    known = ", ".join(sorted({n.removeprefix("fault_") for n in FAULT_NAMES} | {"leakage"}))
    raise BadInputError(f"fault {name}", f"unknown fault (known: {known})")

"""Simulator parameters: every default in one typed object, with its source (docs/physics.md section 7).

Load overrides from JSON or TOML with :func:`load_params`; unknown keys are an error.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field, model_validator

# The physical range of every value, beyond the sign and share constraints on each field: what a bench SMA rig of
# this kind (a coiled Flexinol actuator in a silicone limb, a bench supply, a thermocouple, a camera) can have. A
# value outside is a typo or an attack, not a rig: 1e308 for a supply's voltage once raised the simulated supply's
# limit with it. Supplies: 60 V DC, the safety extra-low voltage limit (IEC 61140) no bench SMA supply exceeds.
MAX_SUPPLY_V = 60.0
PLAUSIBLE: dict[str, tuple[float, float]] = {
    "L_mm": (1.0, 1000.0), "b_mm": (1.0, 1000.0), "h_mm": (0.1, 100.0), "w_mm": (0.1, 100.0),
    "E_limb_MPa": (0.01, 1e4), "theta_tau_s": (1e-3, 100.0),
    "d_mm": (0.01, 5.0), "D_mm": (0.1, 100.0), "n_turns": (1.0, 10000.0), "delta0_mm": (0.01, 1000.0),
    "L_wire_m": (0.001, 100.0), "R_lead_ohm": (0.0, 100.0),
    "A_s_C": (-100.0, 300.0), "A_f_C": (-100.0, 300.0), "M_s_C": (-100.0, 300.0), "M_f_C": (-100.0, 300.0),
    "C_A_MPa_per_C": (0.1, 1e6), "C_M_MPa_per_C": (0.1, 1e6),   # 1e6: no stress shift (the control of a test)
    "sigma_cr_MPa": (0.0, 2000.0),
    "detwinned_fraction": (0.0, 1.0), "E_A_MPa": (1e3, 3e5), "E_M_MPa": (1e3, 3e5), "nu": (0.0, 0.5),
    "eps_L": (1e-4, 0.2),
    "density_kg_m3": (1e3, 2e4), "c_J_kgK": (100.0, 5000.0), "H_J_kg": (0.0, 1e6), "h_W_m2K": (0.1, 1e4),
    "T_amb_C": (-50.0, 100.0), "tc_beta": (0.0, 1.0), "tc_tau_s": (1e-3, 600.0),
    "junction_C_J_K": (0.0, 1e3), "junction_G_wire_W_K": (0.0, 100.0), "junction_G_amb_W_K": (0.0, 100.0),
    "rho_M_uohm_cm": (1.0, 1e4), "rho_A_uohm_cm": (1.0, 1e4), "alpha_M_per_K": (-0.1, 0.1),
    "alpha_A_per_K": (-0.1, 0.1), "kappa_M_per_MPa": (-0.1, 0.1), "kappa_A_per_MPa": (-0.1, 0.1),
    "V_max_V": (0.01, MAX_SUPPLY_V), "psu_rate_hz": (0.1, 1e4), "i_noise_A": (0.0, 1.0),
    "i_resolution_A": (1e-9, 1.0), "i_gain_err": (0.0, 0.5), "i_offset_err_A": (0.0, 1.0), "V_noise_V": (0.0, 1.0),
    "V_resolution_V": (1e-9, 1.0), "V_gain_err": (0.0, 0.5), "V_offset_err_V": (0.0, 1.0), "run_drift": (0.0, 1.0),
    "tc_rate_hz": (0.1, 1e4), "tc_noise_C": (0.0, 50.0), "tc_resolution_C": (1e-6, 10.0), "tc_bias_C": (0.0, 50.0),
    "cam_rate_hz": (0.1, 1e4), "cam_noise_deg": (0.0, 90.0), "cam_bias_deg": (0.0, 90.0), "cam_latency_s": (0.0, 10.0),
    "cam_drop_prob": (0.0, 1.0), "cam_outlier_prob": (0.0, 1.0), "cam_outlier_deg": (0.0, 180.0),
    "plate_rate_hz": (0.1, 1e4), "plate_noise_N": (0.0, 10.0), "physics_dt_s": (1e-5, 0.05),
}


def _p(default: float | None, source: str, **kw) -> float:
    return Field(default, description=source, **kw)


class SimParams(BaseModel):
    """Physical and sensor parameters of the simulated limb. Units are in the names."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=False)

    # Limb (paper, section II/III)
    L_mm: float = _p(105.0, "limb length; paper", gt=0)
    b_mm: float = _p(60.0, "limb width; paper", gt=0)
    h_mm: float = _p(3.5, "limb thickness; paper", gt=0)
    w_mm: float = _p(3.5, "SMA offset from the neutral axis; paper", gt=0)
    E_limb_MPa: float = _p(1.79, "silicone Young's modulus; paper", gt=0)
    theta_tau_s: float = _p(0.2, "limb settling time constant; docs/physics.md 3 (0.1-0.3 s)", gt=0)

    # Wire and coil
    d_mm: float = _p(0.508, "wire diameter, Flexinol 0.020 in; paper", gt=0)
    D_mm: float = _p(3.0, "coil mean diameter; estimate", gt=0)
    n_turns: float = _p(42.0, "active turns; estimate", gt=0)
    delta0_mm: float = _p(
        15.6, "installed pre-extension; calibrated: coil caps near 2.66 N (45 deg), 2.5 N at ~145 C wire", gt=0
    )
    L_wire_m: float = _p(0.39, "wire length; calibrated: R about 1.80 ohm cold, 1.66-1.68 hot", gt=0)
    R_lead_ohm: float = _p(0.0, "lead and contact resistance; calibration knob", ge=0)

    # Phase transformation (90 C Flexinol)
    # Read as stress-free: a NiTi alloy's transformation temperatures are specified without load (DSC,
    # ASTM F2004; bend and free recovery, ASTM F2082), and Dynalloy's TCF1140 names the HT alloy by its
    # 90 degC austenite start while drawing its strain curves, separately, "at 172 MPa". The step adds the
    # stress shift sigma/C itself. The other reading (these read off the 172 MPa curves, the stress-free
    # values about 17 degC lower) was tried and is reported in docs/simulator.md.
    A_s_C: float = _p(88.0, "austenite start, stress-free; Dynalloy HT (TCF1140: the 90 degC alloy)")
    A_f_C: float = _p(98.0, "austenite finish, stress-free; typical Dynalloy HT")
    M_s_C: float = _p(72.0, "martensite start, stress-free; typical Dynalloy HT")
    M_f_C: float = _p(62.0, "martensite finish, stress-free; typical Dynalloy HT")
    C_A_MPa_per_C: float = _p(10.3, "stress influence coefficient; Gilardi 2010, Brinson 1993 (typical 6-13); "
                              "docs/physics.md 9.3", gt=0)
    C_M_MPa_per_C: float = _p(10.3, "stress influence coefficient; as C_A", gt=0)
    sigma_cr_MPa: float = _p(
        70.0,
        "critical stress of detwinning on cooling, against the wire stress the step computes "
        "(no Wahl factor): the detwinned share re-forms at M + max(sigma - sigma_cr, 0)/C_M "
        "(Brinson 1993, sigma_s^cr); Dynalloy's Flexinol springs: 'the cooling deformation force "
        "is based on ~10,000 psi (70 MPa)'; 56-70 MPa with the Wahl factor",
        ge=0,
    )
    detwinned_fraction: float | None = _p(
        None,
        "share of the martensite that is detwinned and carries the coil's "
        "strain; None: delta0/delta_L_coil (Brinson 1993's xi_S, docs/physics.md 9.2); "
        "1.0: the single-population coil of sections 1-8",
        gt=0,
        le=1,
    )
    E_A_MPa: float = _p(75e3, "austenite modulus; Gilardi 2010", gt=0)
    E_M_MPa: float = _p(28e3, "martensite modulus; Gilardi 2010", gt=0)
    nu: float = _p(0.33, "Poisson ratio; Dynalloy", gt=0, lt=0.5)
    eps_L: float = _p(0.04, "maximum recoverable strain; Brinson, Dynalloy (0.023-0.067)", gt=0)

    # Thermal
    density_kg_m3: float = _p(6450.0, "NiTi density; Dynalloy", gt=0)
    c_J_kgK: float = _p(837.0, "specific heat; Dynalloy", gt=0)
    H_J_kg: float = _p(24.2e3, "latent heat of transformation; Dynalloy", ge=0)
    h_W_m2K: float = _p(45.0, "effective convection (Churchill-Chu + radiation + clamps), 30-70; "
                         "45 gives tau about 15 s and cooling from 150 C below M_f in just over 30 s", gt=0)
    T_amb_C: float = _p(25.0, "ambient temperature")
    tc_beta: float = _p(
        0.90,
        "thermocouple coupling to the wire at the base: conduction decays over sqrt(k d/4h), "
        "5-7 mm, so a junction a turn from the clamp reads 0.75-0.9 of the rise (docs/physics.md 9.4); "
        "calibrated to the stated target: the R knee (95 % of the heating drop) near the paper's 90 C "
        "on the thermocouple (90.9 C on the 20-min triangle since kappa acts on the axial stress)",
        gt=0,
        le=1,
    )
    tc_tau_s: float = _p(2.6, "thermocouple lag, 0.5 mm junction in air", gt=0)
    # The junction as a node of its own (docs/physics.md 12): a bead in the silicone at the coil's base that
    # the wire heats through G_wire and that loses heat to the room through G_amb. Its capacity 0 (the
    # datasheet twin): no node, and the reading is the lag above of tc_beta times the wire's rise. The
    # values come from identification on the lab's recordings (smasense twin fit), not from a datasheet.
    junction_C_J_K: float = _p(0.0, "heat capacity of the junction and the silicone it sits in; 0: no node", ge=0)
    junction_G_wire_W_K: float = _p(0.0, "conductance from the wire to the junction (heat leaves the wire)", ge=0)
    junction_G_amb_W_K: float = _p(0.0, "conductance from the junction to the room", ge=0)

    # Resistance (Song, Kubica & Gorbet, CANSMART 2011). TCF1140's approximate values (martensite 80,
    # austenite 100 uohm cm) would make R rise on heating, against the drop the paper measures.
    rho_M_uohm_cm: float = _p(93.7, "martensite resistivity at 25 C", gt=0)
    rho_A_uohm_cm: float = _p(83.4, "austenite resistivity at 25 C", gt=0)
    alpha_M_per_K: float = _p(1.2e-3, "martensite temperature coefficient")
    alpha_A_per_K: float = _p(1.7e-4, "austenite temperature coefficient")
    kappa_M_per_MPa: float = _p(1.6e-4, "martensite stress coefficient, measured on wires in tension; the step applies "
                                "it to the coil wire's axial normal stress F sin(alpha)/A (physics.axial_stress_MPa), "
                                "not to its shear: torsion changes neither the wire's length nor, for an isotropic "
                                "conductor, its axial resistivity to first order")
    kappa_A_per_MPa: float = _p(8.4e-5, "austenite stress coefficient; as kappa_M, on the axial stress")

    # Power supply: a Rigol DP832 without its high-resolution option (docs/physics.md 6: 10 mV voltage and 1 mA
    # current readback). The DP832A, or the DP832 with the option, reads back to 1 mV / 1 mA: V_resolution_V = 0.001.
    V_max_V: float = _p(3.2, "output limit of the simulated supply channel", gt=0)
    psu_rate_hz: float = _p(10.0, "readback rate; 5-10 Hz", gt=0)
    i_noise_A: float = _p(0.7e-3, "current readback noise; 0.5-1 mA", ge=0)
    i_resolution_A: float = _p(1e-3, "current readback resolution", gt=0)
    i_gain_err: float = _p(0.0015, "current accuracy, proportional part (per-session)", ge=0)
    i_offset_err_A: float = _p(5e-3, "current accuracy, offset part (per-session)", ge=0)
    V_noise_V: float = _p(3e-3, "voltage readback noise", ge=0)
    V_resolution_V: float = _p(10e-3, "voltage readback resolution; Rigol DP832 without its high-resolution option "
                               "(docs/physics.md 6); 1 mV with it, or on a DP832A", gt=0)
    V_gain_err: float = _p(0.0005, "voltage accuracy, proportional part (per-session)", ge=0)
    V_offset_err_V: float = _p(10e-3, "voltage accuracy, offset part (per-session)", ge=0)
    run_drift: float = _p(0.0, "how far a run's supply and thermocouple errors move about its bench's, as a share of "
                          "the accuracy specification above: each run adds a draw of that share of it (0: a bench's "
                          "runs read through one unchanging instrument; docs/simulator.md, 'What a lab must hold')",
                          ge=0, le=1)

    # Thermocouple (MAX31855K-like)
    tc_rate_hz: float = _p(10.0, "conversion rate", gt=0)
    tc_noise_C: float = _p(0.15, "white noise; 0.1-0.25 C", ge=0)
    tc_resolution_C: float = _p(0.25, "quantisation", gt=0)
    tc_bias_C: float = _p(1.0, "per-session bias drawn in U(-b, b)", ge=0)

    # Camera (AprilTag)
    cam_rate_hz: float = _p(30.0, "frame rate", gt=0)
    cam_noise_deg: float = _p(0.2, "angle noise; 0.1-0.3 deg", ge=0)
    cam_bias_deg: float = _p(0.7, "per-session error of the angle's zero, drawn in U(-b, b): the lab's undriven limbs "
                             "rest at -0.68 and -0.73 deg (limb1, two sessions) and -0.03 deg (limb0) in the ezloophw "
                             "recordings (docs/simulator.md, 'One bench')", ge=0)
    cam_latency_s: float = _p(0.045, "latency; 30-60 ms", ge=0)
    cam_drop_prob: float = _p(0.01, "probability a frame is lost (value held)", ge=0, le=1)
    cam_outlier_prob: float = _p(1.5e-4, "probability of an outlier frame: the lab's ezloophw recordings hold one "
                                 "lone jump of more than 2 deg (6 deg and back) in 6,574 frames of the two limbs "
                                 "(95 % Poisson interval 4e-6 to 8.5e-4)", ge=0, le=1)
    cam_outlier_deg: float = _p(5.0, "outlier size (the recordings' one: 6 deg)", ge=0)

    # Force plate
    plate_rate_hz: float = _p(50.0, "force plate rate", gt=0)
    plate_noise_N: float = _p(0.003, "noise floor of a few mN", ge=0)

    # Stepping
    physics_dt_s: float = _p(0.01, "physics step; docs/physics.md", gt=0, le=0.05)

    @model_validator(mode="after")
    def _physical(self) -> "SimParams":
        for name, (lo, hi) in PLAUSIBLE.items():
            v = getattr(self, name)
            if v is not None and not lo <= v <= hi:
                raise ValueError(f"{name} = {v:g} is outside the physical range {lo:g}..{hi:g} of a bench SMA rig")
        return self

    @model_validator(mode="after")
    def _junction(self) -> "SimParams":
        if self.junction_C_J_K > 0 and self.junction_G_wire_W_K + self.junction_G_amb_W_K <= 0:
            raise ValueError("a junction node (junction_C_J_K > 0) needs a conductance to the wire or the room")
        return self

    @property
    def wire_area_m2(self) -> float:
        return math.pi * (self.d_mm * 1e-3) ** 2 / 4.0

    @property
    def wire_mass_kg(self) -> float:
        return self.density_kg_m3 * self.wire_area_m2 * self.L_wire_m

    @property
    def wire_surface_m2(self) -> float:
        return math.pi * self.d_mm * 1e-3 * self.L_wire_m

    @property
    def thermal_tau_s(self) -> float:
        return self.wire_mass_kg * self.c_J_kgK / (self.h_W_m2K * self.wire_surface_m2)

    @property
    def zeta_N(self) -> float:
        return 4.0 * self.E_limb_MPa * (self.b_mm * self.h_mm**3 / 12.0) / (self.L_mm * self.w_mm)


# the ezloophw logger's largest duty: 0.35 on every coil it drove in each of the lab's four recordings (a twin file
# written before [drive] recorded its own duty_max takes it)
LOGGER_DUTY_MAX = 0.35

# A pyvisa-sim instrument: a generic single-channel SCPI supply (replies cannot follow other state,
# so the measured current is a fixed value here; the physics-following path is the simulated rig).
spec: "1.1"
devices:
  psu:
    eom:
      ASRL INSTR:
        q: "\n"
        r: "\n"
    error: ERROR
    dialogues:
      - q: "*IDN?"
        r: "SMASENSE,SIM-PSU,0,1.0"
      - q: "MEAS:CURR?"
        r: "0.5120"
      - q: "VOLT:PROT:TRIP?"
        r: "0"
      - q: "CURR:PROT:TRIP?"
        r: "0"
    properties:
      voltage:
        default: 0.0
        getter:
          q: "VOLT?"
          r: "{:.4f}"
        setter:
          q: "VOLT {}"
        specs:
          min: 0
          max: 30
          type: float
      current:
        default: 1.0
        getter:
          q: "CURR?"
          r: "{:.4f}"
        setter:
          q: "CURR {}"
        specs:
          min: 0
          max: 5
          type: float
      output:
        default: 0
        getter:
          q: "OUTP?"
          r: "{:d}"
        setter:
          q: "OUTP {}"
        specs:
          valid: [0, 1]
          type: int
      ovp_level:
        default: 33.0
        getter:
          q: "VOLT:PROT?"
          r: "{:.4f}"
        setter:
          q: "VOLT:PROT {}"
        specs:
          min: 0
          max: 33
          type: float
      ovp_state:
        default: 1
        getter:
          q: "VOLT:PROT:STAT?"
          r: "{:d}"
        setter:
          q: "VOLT:PROT:STAT {}"
        specs:
          valid: [0, 1]
          type: int
      ocp_level:
        default: 5.5
        getter:
          q: "CURR:PROT?"
          r: "{:.4f}"
        setter:
          q: "CURR:PROT {}"
        specs:
          min: 0
          max: 5.5
          type: float
      ocp_state:
        default: 1
        getter:
          q: "CURR:PROT:STAT?"
          r: "{:d}"
        setter:
          q: "CURR:PROT:STAT {}"
        specs:
          valid: [0, 1]
          type: int
      measured_voltage:
        default: 0.9210
        getter:
          q: "MEAS:VOLT?"
          r: "{:.4f}"
        setter:
          q: "MEAS:VOLT {}"
        specs:
          type: float
resources:
  ASRL1::INSTR:
    device: psu

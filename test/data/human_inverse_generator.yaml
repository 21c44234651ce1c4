# Issue 9's human preset with the inverse-model saccade generator (cns.controller
# saccade_generator), kept for its tests: muscles on the paper's 0..120 pps scale, no
# motoneuron pool. config/oculomotor_human.yaml is the preset (issue 18).
# Human horizontal saccades: the paper's muscle model (Spirito 2025) in a dimensional
# (SI) eye plant, with activation dynamics, Brown's force–velocity and the saccade
# generator in the CNS slot. Every number: docs/physiology.md (source of each).
# Units: θ rad (REP 103, positive towards medial_rectus), J kg·m², β N·m·s/rad,
# k N·m/rad, R m/rad, F N, L in L/L_o, L_o m, α pps, time s.
# Validity: |θ*| ≤ 45° (0.785 rad) (cns.angle_limit_rad); docs/physiology.md § Validity.
run:
  mode: stepped
  rate_hz: 1000.0       # 1 ms ticks: the muscles' stiffness and F_V viscosity reach the eye
                        # implicitly (eye.coupling: impedance); saccades within 3 % of peak
                        # velocity and 0.1° of final position of 40 kHz (docs/numerics.md)
  duration_s: 2.0
delays:
  efferent_ms: 0.0
  afferent_ms: 0.0
eye:
  inertia: 4.32e-7      # J = (2/5) m r², m = 7.5 g, r = 12 mm
  damping: 3.034e-4     # β = k·0.1 s: one Voigt element of the orbit with a 0.1 s time constant
  radius: 0.012         # R = globe radius, 12 mm
  stiffness: 3.034e-3   # k, orbital elasticity 0.45 gf/deg at r = 12 mm
  initial_angle: 0.0
  pull_only: true
  coupling: impedance   # muscles publish ∂F/∂L, ∂F/∂L̇; the eye steps the linearized coupled
                        # mechanics exactly (explicit: unstable below 1641 Hz at rest here)
muscles:
  - name: medial_rectus
    direction: 1
    neutral_length: 1.0   # primary position at the optimal length
    initial_alpha: 10.0   # = cns.co_contraction: at rest from t = 0
    max_force: 2.0        # F_o [N]
    optimal_length: 0.04  # L_o [m]
    activation: true
    activation_time_constant_s: 0.005
    deactivation_time_constant_s: 0.01
    force_velocity: true
  - name: lateral_rectus
    direction: -1
    neutral_length: 1.0
    initial_alpha: 10.0
    max_force: 2.0
    optimal_length: 0.04
    activation: true
    activation_time_constant_s: 0.005
    deactivation_time_constant_s: 0.01
    force_velocity: true
spindle:
  optimal_length_mm: 40.0   # = muscles[].optimal_length
  reference_length: 0.7     # stretch ≥ 2.5 mm (L̄) down to L = 0.7625 (θ = 45°)
cns:
  controller: saccade_generator
  targets:                  # [t s, θ* rad]
    - [0.0, 0.0]
    - [0.1, 0.1745]         # 10° towards the medial rectus
    - [0.8, -0.1745]        # 20° back across the midline
    - [1.5, 0.0]
  co_contraction: 10.0      # α of both muscles in the primary position [pps]
  gamma: 0.0
  latency_s: 0.2

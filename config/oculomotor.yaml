# The paper's oculomotor simulation study (Spirito 2025, §6, Table 7) with the default CNS
# controller performing a saccade sequence from spindle feedback only.
# Units: α pps, L in L/L_o, F in F/F_o, θ rad (REP 103, positive towards medial_rectus),
# time s. Table 7's mechanics are normalized (J = R = 1, β = 20): the eye's slow pole
# β/k_θ is ≈ 3–5 s, so a saccade here takes seconds and spans at most ≈ ±0.09 rad
# (README § Units and time scale). Every key: README § Parameters.
run:
  mode: stepped
  rate_hz: 200.0        # 5 ms ticks: spindle poles (85 /s) are integrated exactly per tick
  duration_s: 30.0
delays:
  efferent_ms: 0.0
  afferent_ms: 0.0
eye:
  inertia: 1.0          # J   (Table 7)
  damping: 20.0         # β   (Table 7)
  radius: 1.0           # R   (Table 7)
  initial_angle: 0.0
  pull_only: true
muscles:
  - name: medial_rectus # muscle 1 of Eq. 11: L1 = L10 − Rθ
    direction: 1
    neutral_length: 0.5 # L10 (Table 7)
  - name: lateral_rectus
    direction: -1       # muscle 2: L2 = L20 + Rθ
    neutral_length: 0.5 # L20 (Table 7)
spindle:
  optimal_length_mm: 40.0   # L_o of a human horizontal rectus, order of magnitude
  reference_length: 0.3     # zero stretch at 0.3 L_o: stretches stay above L̄ = 2.5 mm
cns:
  targets:              # [t s, θ* rad]
    - [0.0, 0.0]
    - [1.0, 0.05]
    - [9.0, -0.04]
    - [17.0, 0.02]
    - [23.0, 0.0]
  co_contraction: 60.0
  kp: 4000.0
  ki: 200.0

# Where each boundary variant fails on paper-stokes at dx0 = 0.02 m: variant x wave height.
# The H = 0.1 m row is the methods campaign's runs (same resolved cases: the store computes them once).
#   wavetank campaign stokes-stability-dx0.02
name: stokes-stability-dx0.02
kind: stability
case: paper-stokes
set: {resolution.dx: 0.02, duration: 10.0}
grid:
  boundary: [open_relaxation, relaxation_only, open_only]
  wave.height: [0.1, 0.16]
thresholds: {mae_threshold: 0.05, drift_threshold_m: 0.005, mass_threshold: 0.02}

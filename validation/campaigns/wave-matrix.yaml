# Six regular waves from shallow (kd 0.6) to deep (kd 3.0) water, H/L from 0.015 to 0.072 (W3 and W5 past half
# of Miche's limiting steepness 0.142 tanh kd), on depths that are not whole multiples of dx0, each in a tank
# whose fluid zone is four wavelengths long with a gauge every quarter wavelength. The stream function is the
# target (generation, relaxation zones) and the reference (MAE at every gauge). Each run is at most about
# 1.5 h on 2 cores (0.6-1.3e10 particle-steps); H/dx0 is 8 where that fits in that time.
# The cheapest waves come first, so that a campaign stopped early has the most waves done.
#   wavetank campaign wave-matrix
name: wave-matrix
kind: waves
case: paper-stokes
set: {wave.theory: stream_function, probes: []}
fluid_wavelengths: 4
gauges_per_wavelength: 4
waves:
  W3-kd1.5: {water_depth: 0.47, wave.height: 0.1299, wave.period: 1.18, resolution.dx: 0.0155, duration: 20.0}  # H/L 0.066, H/dx0 8.4
  W5-kd3.0: {water_depth: 0.55, wave.height: 0.0829, wave.period: 0.861, resolution.dx: 0.0103, duration: 16.0}  # H/L 0.072, H/dx0 8.0
  W6-kd2.5: {water_depth: 0.45, wave.height: 0.0396, wave.period: 0.857, resolution.dx: 0.0097, duration: 16.0}  # H/L 0.035, H/dx0 4.1
  W4-kd2.0: {water_depth: 0.53, wave.height: 0.075, wave.period: 1.052, resolution.dx: 0.0094, duration: 19.0}  # H/L 0.045, H/dx0 8.0
  W1-kd0.6: {water_depth: 0.37, wave.height: 0.0581, wave.period: 2.15, resolution.dx: 0.013, duration: 31.0}  # H/L 0.015, H/dx0 4.5
  W2-kd1.0: {water_depth: 0.43, wave.height: 0.081, wave.period: 1.507, resolution.dx: 0.0107, duration: 23.0}  # H/L 0.030, H/dx0 7.6

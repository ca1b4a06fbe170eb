# The three boundary variants on paper-stokes at dx0 = 0.02 m.
#   wavetank campaign stokes-methods-dx0.02
name: stokes-methods-dx0.02
kind: methods
case: paper-stokes
set: {duration: 10.0}
dx: [0.02]
methods: [open_relaxation, relaxation_only, open_only]

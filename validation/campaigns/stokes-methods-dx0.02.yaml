# The three boundary variants on paper-stokes at dx0 = 0.02 m (issues 3 and 5).
#   wavetank campaign validation/campaigns/stokes-methods-dx0.02.yaml
name: stokes-methods-dx0.02
kind: methods
case: paper-stokes
set: {duration: 10.0}
dx: [0.02]
methods: [open_relaxation, relaxation_only, open_only]

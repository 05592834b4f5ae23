# The excitation reference (a figure-eight at a speed swinging +-60 % every 7.3 s) driven by
# backstepping_ct with the nominal model on a plant that differs from it: record it and give
# the bag to `identify` (docs/controllers.md, "Know the robot").
name: excitation
description: "backstepping_ct, nominal model, on the altered Bearcat III; excitation reference"
robot: bearcat_iii_altered.yaml
controller:
  robot: bearcat_iii.yaml
  type: backstepping_ct
  sample_period: 0.02
trajectory:
  type: excitation
  size: 1.5
  peak_speed: 0.6
  modulation: 0.6
  modulation_period: 7.3
duration: 60.0
integration_step: 0.001

# adaptive_ct beside the fixed laws on the same plant variations (sweep, docs/tuning.md): the
# figure-eight tracked by pd_digital and backstepping_ct, both with the nominal model, and by
# adaptive_ct starting from it; the plant varies over the ranges of the altered Bearcat III of
# config/identification/bearcat_iii_altered.yaml (mass +30 %, yaw inertia -25 %, CG 0.15 m,
# viscous friction x2 are corners of this box). Variation i is the same plant for all three.
#   sweep --distribution sweeps/adaptive_vs_fixed.yaml --output runs/adaptive_vs_fixed
count: 1000
seed: 0
integration_step: 0.005   # s, coarser than the scenarios' 1 ms for speed (the numpy loop)
chunk_size: 250
worst_cases: 2
rank_by: rms_y
scenarios:
  - controllers/figure_eight_pd_digital.yaml
  - controllers/figure_eight_backstepping_ct.yaml
  - identification/figure_eight_adaptive_ct.yaml
vary:
  mass: {uniform: [-0.3, 0.3]}                  # x (1 + u)
  inertia_z: {uniform: [-0.25, 0.25]}
  cg_offset: {uniform: [-0.05, 0.05]}           # m added: 0.05 to 0.15 m
  wheel_viscous_friction: {uniform: [-0.5, 1.0]}  # x 0.5 to x 2

# Monte Carlo robustness of a gain set (sweep, docs/tuning.md): which quantities vary, how,
# how many variations, the seed. Every variation draws each quantity below once.
#   sweep --distribution sweeps/bearcat_robustness.yaml --output runs/sweep
# relative quantities: nominal x (1 + u); offsets: nominal + u; the others are u itself.
count: 2000
seed: 0
integration_step: 0.005   # s, coarser than the scenarios' own 1 ms (the default) for speed; latency and jitter are whole steps of it
chunk_size: 500           # variations per batched simulation (the unit of work)
worst_cases: 3
rank_by: max_position
error_bound: 0.25         # m and rad: a run whose error leaves it fails (default: automatic)
scenarios:
  - paper/pd_digital_case1.yaml
  - controllers/figure_eight_pd_digital.yaml
vary:
  mass: {uniform: [-0.2, 0.2]}                 # x (1 + u)
  inertia_z: {uniform: [-0.2, 0.2]}
  cg_offset: {normal: [0.0, 0.01], clip: [-0.03, 0.03]}   # m added
  wheel_radius: {uniform: [-0.03, 0.03]}        # tyre wear and pressure
  wheel_viscous_friction: {uniform: [-0.5, 0.5]}
  max_wheel_torque: {uniform: [-0.3, 0.0]}      # a weaker motor, never a stronger one
  disturbance_fx: {uniform: [-2.0, 2.0]}        # N added to the scenario's tau_d
  disturbance_fy: {uniform: [-2.0, 2.0]}
  disturbance_mz: {uniform: [-0.5, 0.5]}        # N m
  initial_x: {normal: [0.0, 0.01]}              # m, start off the scenario's start
  initial_y: {normal: [0.0, 0.01]}
  initial_theta: {normal: [0.0, 0.01]}          # rad
  noise_position: {uniform: [0.0, 0.001]}       # m, std of the odometry noise
  noise_heading: {uniform: [0.0, 0.001]}        # rad
  noise_velocity: {constant: 0.002}             # m/s
  noise_rate: {constant: 0.002}                 # rad/s
  latency: {uniform: [0.0, 0.01]}               # s, measurement to wheels
  sample_jitter: {uniform: [0.0, 0.01]}         # s, each sample's command up to this later

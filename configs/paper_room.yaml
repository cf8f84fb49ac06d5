# The paper's second experiment (SPEC section 10; its Figs. 8–9): three drones cover the paper's
# room for 2100 s while their camera views are fused into a mesh; from 600 s an operator model
# steers the drones' average pose to the parts of the model that look worst. The experiment runs
# the same mission once per reconstruction condition, operator model and seed, and writes each
# condition's report.html and the comparison of the two.
scenario:
  name: paper_room
  duration: 2100       # s
  dt: 0.05             # s

stealth:
  mode: exact

# Spread 2.5 m around p̄ = (0, 0, 2.2) in P = [−4,4]×[−4,4]×[2.0,2.4], each camera pitched 1.2 rad
# down and its yaw pointing outward (each seed jitters the start, see experiment.initial_jitter).
drones:
  initial:
    - [2.5, 0.0, 2.2, 0.0, 1.2]
    - [-1.25, 2.1650635094610964, 2.2, 2.0943951023931953, 1.2]
    - [-1.25, -2.1650635094610964, 2.2, -2.0943951023931953, 1.2]

operator:
  input:
    type: none           # the experiment sets each run's operator
  guidance:              # the oracle and confidence operators
    start: 600           # s, when the operator joins (as in the paper)
    patch_size: 0.4      # m
    rescore_period: 20   # s between looks at the model
    dwell_timeout: 90    # s
    improvement: 0.5     # a patch is done when its badness halves

reconstruction:
  enabled: true
  # The model is built from the drones' images by stereo matching (rgb_stereo), and in the control
  # condition from the rendered depth with depth-sensor noise (depth): experiment.conditions. With
  # `--set experiment.conditions=[]` only this mode runs.
  mode: rgb_stereo
  scene: scenes/paper_room.yaml
  capture_period: 1.0  # s
  camera: {width: 320, height: 240, hfov_deg: 87}
  noise: {model: nguyen2012, seed: 0}   # the depth noise of mode depth; the seed also seeds the image noise
  stereo:
    noise_sigma: 3                      # grey levels of image noise
    keyframe: {translation: 0.05, rotation_deg: 5, history: 64}
    pairs: {target_ratio: 0.12, min_ratio: 0.05, max_ratio: 0.3, max_rotation_deg: 25, min_overlap: 0.5, sources: 2}
    min_depth: 0.5                      # m
    sgbm: {block_size: 5, uniqueness: 10, speckle_window: 100, speckle_range: 2, max_disparities: 128}
    texture_threshold: 2                # grey levels of noise-free local contrast
    consistency: 0.03                   # relative depth agreement of the two sources
    max_depth_error: 0.03               # m: drop depths that a quarter pixel of disparity moves more (half the truncation)
    surface: {max_incidence_deg: 60}    # drop depths on surfaces seen more obliquely (the plane fitted around each)
  fusion: {voxel: 0.02, truncation: 0.06, depth_max: 4.0, reject_occluded: true, occlusion_min_weight: 4, occlusion_search: 2, mesh_min_weight: 2}  # the occlusion rule and the mesh's least weight: rgb_stereo only
  metrics_period: 60   # s
  observable: {spacing: 0.5, max_range: 4.0}
  sample_density: 2500 # samples per m² (2 cm spacing)

experiment:
  conditions: [rgb_stereo, depth]  # the experiment and its control, in DIR/rgb_stereo/ and DIR/depth/
  operators: [none, oracle, confidence]
  seeds: [1, 2, 3]
  initial_jitter: 0.3              # m, in x and y
  snapshots: [300, 600, 900, 1200, 2100]

output:
  record_every: 20     # 1 s rows in the time series

# Every other key takes the paper's value (see README: configuration keys).

# E-room, autonomous only (SPEC section 10; the paper's Figs. 8–9): three drones cover the paper's
# room with no operator input while their camera views are fused into a mesh and scored against
# the ground truth.
scenario:
  name: room_autonomous
  duration: 2100       # s
  dt: 0.05             # s

stealth:
  mode: exact

# Spread 2.5 m around p̄ = (0, 0, 2.2) in P = [−4,4]×[−4,4]×[2.0,2.4], each camera pitched 1.2 rad
# down and its yaw pointing outward.
drones:
  initial:
    - [2.5, 0.0, 2.2, 0.0, 1.2]
    - [-1.25, 2.1650635094610964, 2.2, 2.0943951023931953, 1.2]
    - [-1.25, -2.1650635094610964, 2.2, -2.0943951023931953, 1.2]

operator:
  input:
    type: zero

reconstruction:
  enabled: true
  scene: scenes/paper_room.yaml
  capture_period: 1.0  # s
  camera: {width: 320, height: 240, hfov_deg: 87}
  noise: {model: nguyen2012, seed: 0}
  fusion: {voxel: 0.02, truncation: 0.06, depth_max: 4.0}
  metrics_period: 60   # s
  observable: {spacing: 0.5, max_range: 4.0}
  sample_density: 2500 # samples per m² (2 cm spacing)

# Every other key takes the paper's value (see README: configuration keys).

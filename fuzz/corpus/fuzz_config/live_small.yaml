# A small, fast mission for `stealthcov serve` and its tests: the middle 4×4 m of the paper's room
# on a coarse grid, three drones, and a low-resolution reconstruction so that a model appears
# within seconds.
scenario:
  name: live_small
  duration: 600        # s
  dt: 0.05             # s

stealth:
  mode: exact

grid:
  lo: [-2, -2, 0.4]
  hi: [2, 2, 1.4]
  cell_size: 0.5
  yaw_bins: 8
  pitch_bins: 2

safety:
  flight_lo: [-2, -2, 2.0]
  flight_hi: [2, 2, 2.4]

# Spread 1 m around p̄ = (0, 0, 2.2), each camera pitched 1.2 rad down, its yaw pointing outward.
drones:
  initial:
    - [1.0, 0.0, 2.2, 0.0, 1.2]
    - [-0.5, 0.8660254037844386, 2.2, 2.0943951023931953, 1.2]
    - [-0.5, -0.8660254037844386, 2.2, -2.0943951023931953, 1.2]

operator:
  deadman_timeout: 0.3 # s of wall time for a live operator

reconstruction:
  enabled: true
  scene: scenes/paper_room.yaml
  capture_period: 1.0  # s
  camera: {width: 160, height: 120, hfov_deg: 87}
  noise: {model: nguyen2012, seed: 0}
  fusion: {voxel: 0.04, truncation: 0.12, depth_max: 4.0}
  metrics_period: 10   # s
  observable: {spacing: 1.0, max_range: 4.0}
  sample_density: 400  # samples per m² (5 cm spacing)

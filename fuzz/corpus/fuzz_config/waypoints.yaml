scenario: {name: w, duration: 10, dt: 0.1, variants: [off, paper, exact]}
grid: {lo: [-2, -2, 0.4], hi: [2, 2, 1.2], cell_size: 0.4, yaw_bins: 3, pitch_bins: 2, pitch_range: [0, 1.5707963]}
drones:
  initial: [[0, 0, 2.2, 0, 1.5], [1, 1, 2.1, 3.1, 0.2]]
safety: {flight_lo: [-2, -2, 2.0], flight_hi: [2, 2, 2.4], pitch_min: 0.1, barrier_gain: 1, input_limit: 0.05}
stealth: {mode: exact, basis: delete_column, deleted_column: 2}
operator:
  max_linear: 0.3
  input:
    type: waypoints
    waypoints: [[0, 0, 0, 2.2, 0, 1.5], [5, 1, 1, 2.3, 0.5, 1.0]]
output: {record_every: 2, plots: false}

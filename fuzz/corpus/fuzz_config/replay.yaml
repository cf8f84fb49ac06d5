drones: {initial: [[0, 0, 2.2, 0, 1.5], [0.5, 0, 2.2, 1, 1.2]]}
operator: {input: {type: replay, file: missing.csv}, deadman_timeout: 0.5}
experiment: {operators: [none, replay], seeds: [1, 2], initial_jitter: 0.2, snapshots: [1]}

drones: {initial: [[0, 0, 2.2, 0, 1.5]]}
importance: {delta: 0.5, initial: 1, observer: paper_literal}
performance: {gamma: 4e-4, a: 1, slack_weight: 1e4}
sensing: {D: 1.4, sigma1: 0.15, sigma2: 0.15, sigma3: 0.3, sigma_bar1: 0.12, sigma_bar2: 0.12}
evaluation: {threads: 1, culling: false, cull_epsilon: 1e-10}
operator: {input: {type: circle, omega: 0.05, angular_rate: [0.01, -0.002]}}

# E-circle (SPEC section 10; the paper's Figs. 6–7): the operator commands a circle of radius 1 m
# for the drones' average while three drones run coverage control, with each stealth mode.
scenario:
  name: paper_circle
  duration: 300        # s
  dt: 0.05             # s
  variants: [off, paper, exact]

# Three drones spread around p̄ = (0, 0, 2.2), cameras straight down (ō = (0, 0, −1)), each
# camera's yaw pointing outward so that ∂ō/∂θ has full rank 2.
drones:
  initial:
    - [1.0, 0.0, 2.2, 0.0, 1.5707963267948966]
    - [-0.5, 0.8660254037844386, 2.2, 2.0943951023931953, 1.5707963267948966]
    - [-0.5, -0.8660254037844386, 2.2, -2.0943951023931953, 1.5707963267948966]

operator:
  input:
    type: circle
    omega: 0.05        # rad/s: u_h = [−ω sin ωt, ω cos ωt, 0, 0, 0]

# Every other key takes the paper's value (see README: configuration keys).

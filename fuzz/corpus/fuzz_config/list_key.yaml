drones: {initial: [[0,0,2.2,0,1.5]]}
grid: {[1]: 2}

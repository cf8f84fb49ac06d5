#!/usr/bin/env python3
"""Vertices of model meshes (a run's mesh.ply, binary PLY with double x, y, z and uchar r, g, b)
inside the paper room's walls (|x|, |y| < 4.4 m), counted by height band around the floor (z = 0).

Usage: python3 scripts/mesh_heights.py DIR/<cell>/mesh.ply ...
"""
import struct
import sys

BANDS = [(-1e9, -0.25), (-0.25, -0.05), (-0.05, 0.05), (0.05, 0.25)]


def vertices(path):
    with open(path, 'rb') as f:
        count = 0
        while True:
            line = f.readline().decode().strip()
            if line.startswith('element vertex'):
                count = int(line.split()[-1])
            if line == 'end_header':
                break
        data = f.read(count * 27)
    return [struct.unpack_from('<ddd', data, 27 * i) for i in range(count)]


print('mesh', 'z<-0.25', '[-0.25,-0.05)', '[-0.05,0.05)', '[0.05,0.25)', sep='\t')
for path in sys.argv[1:]:
    inside = [p for p in vertices(path) if abs(p[0]) < 4.4 and abs(p[1]) < 4.4]
    print(path, *[sum(1 for p in inside if lo <= p[2] < hi) for lo, hi in BANDS], sep='\t')

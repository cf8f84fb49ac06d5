# The paper's room: a 9 m × 9 m room (inner wall faces at ±4.5 m, 2.8 m high, no ceiling) with a
# wardrobe, a table and two sofas. World frame: metres, z up, floor at z = 0.
#
# Format (every key below is required unless marked optional; unknown keys are errors):
#   furniture_footprint: {min: [x, y], max: [x, y]}  every corner of every furniture box lies in it
#   max_furniture_top: h                             every furniture box ends below z = h
#   materials:                                       name -> procedural material
#     NAME: {texture: flat|plaster|wood|tiles|fabric,
#            color: [r, g, b],                       in [0, 1]
#            color2: [r, g, b],                      optional: grout, grain, blotches
#            scale: s}                               optional, metres: tile edge, plank width,
#                                                    blotch size
#   objects:                                         each becomes one labelled object
#     - name: NAME
#       kind: structure|furniture                    structure is exempt from the two limits
#       origin: [x, y, z]                            optional, world position of the object frame
#       yaw_deg: a                                   optional, object frame turn about world z
#       scored: true|false                           optional (default true): false leaves the
#                                                    object's surface out of the ground truth
#                                                    scored for recall and completeness (model
#                                                    surface near it still counts as precise)
#       boxes:
#         - {centre: [x, y, z],                      in the object frame
#            size: [sx, sy, sz],                     full edge lengths along the box axes
#            yaw_deg: a,                             optional, turn about the box's own z axis
#            material: NAME}
#   regions:                                         optional: scored apart as well (recall@5cm of
#                                                    the ground truth in it, floater area of the model)
#     - {name: NAME,
#        object: NAME,                               the region is the air over this object: its
#        margin: m,                                  footprint (bounding rectangle of its boxes in
#        z: [z_min, z_max]}                          the object frame) grown by m, between these
#                                                    world heights
#
# Wood grain runs along the longer edge of each face.

furniture_footprint: {min: [-4.0, -4.0], max: [4.0, 4.0]}
max_furniture_top: 1.9

materials:
  floor_tiles:   {texture: tiles,   color: [0.80, 0.76, 0.70], color2: [0.40, 0.38, 0.35], scale: 0.5}
  wall_plaster:  {texture: plaster, color: [0.90, 0.88, 0.82], color2: [0.72, 0.69, 0.62], scale: 0.35}
  oak:           {texture: wood,    color: [0.68, 0.50, 0.31], color2: [0.45, 0.30, 0.17], scale: 0.14}
  walnut:        {texture: wood,    color: [0.52, 0.35, 0.22], color2: [0.30, 0.19, 0.11], scale: 0.12}
  brushed_metal: {texture: flat,    color: [0.76, 0.76, 0.80]}
  fabric_blue:   {texture: fabric,  color: [0.30, 0.42, 0.64], color2: [0.16, 0.24, 0.40], scale: 0.06}
  cushion_blue:  {texture: fabric,  color: [0.42, 0.55, 0.76], color2: [0.24, 0.33, 0.52], scale: 0.05}
  fabric_olive:  {texture: fabric,  color: [0.52, 0.54, 0.31], color2: [0.32, 0.34, 0.18], scale: 0.06}
  cushion_olive: {texture: fabric,  color: [0.66, 0.64, 0.42], color2: [0.42, 0.41, 0.25], scale: 0.05}

objects:
  - name: floor
    kind: structure
    boxes:
      - {centre: [0.0, 0.0, -0.05], size: [9.2, 9.2, 0.1], material: floor_tiles}

  # 10 cm thick walls outside the ±4.5 m inner faces; the ±y walls run across the corners. Not
  # scored: the coverage objective (Q) and the paper's evaluation are about the floor and the
  # furniture, and the walls would be half of the scored surface.
  - name: walls
    kind: structure
    scored: false
    boxes:
      - {centre: [0.0, 4.55, 1.4], size: [9.2, 0.1, 2.8], material: wall_plaster}
      - {centre: [0.0, -4.55, 1.4], size: [9.2, 0.1, 2.8], material: wall_plaster}
      - {centre: [4.55, 0.0, 1.4], size: [0.1, 9.0, 2.8], material: wall_plaster}
      - {centre: [-4.55, 0.0, 1.4], size: [0.1, 9.0, 2.8], material: wall_plaster}

  # 1.2 m wide, 0.6 m deep, 1.86 m high; doors face -y.
  - name: wardrobe
    kind: furniture
    origin: [2.6, 3.55, 0.0]
    yaw_deg: 0
    boxes:
      - {centre: [0.0, 0.02, 0.04], size: [1.16, 0.54, 0.08], material: walnut}        # plinth
      - {centre: [0.0, 0.0, 0.95], size: [1.2, 0.6, 1.74], material: oak}              # body
      - {centre: [0.0, -0.01, 1.84], size: [1.24, 0.64, 0.04], material: walnut}       # cornice
      - {centre: [-0.2975, -0.31, 0.95], size: [0.585, 0.02, 1.7], material: oak}      # left door
      - {centre: [0.2975, -0.31, 0.95], size: [0.585, 0.02, 1.7], material: oak}       # right door
      - {centre: [-0.05, -0.335, 1.0], size: [0.02, 0.03, 0.3], material: brushed_metal}
      - {centre: [0.05, -0.335, 1.0], size: [0.02, 0.03, 0.3], material: brushed_metal}

  # 1.6 m × 0.9 m top at 0.76 m on four legs: the floor below is hidden from most views.
  - name: table
    kind: furniture
    origin: [0.4, 0.3, 0.0]
    yaw_deg: 12
    boxes:
      - {centre: [0.0, 0.0, 0.74], size: [1.6, 0.9, 0.04], material: walnut}           # top
      - {centre: [0.0, 0.4, 0.66], size: [1.38, 0.02, 0.12], material: walnut}         # aprons
      - {centre: [0.0, -0.4, 0.66], size: [1.38, 0.02, 0.12], material: walnut}
      - {centre: [0.72, 0.37, 0.36], size: [0.06, 0.06, 0.72], material: walnut}       # legs
      - {centre: [-0.72, 0.37, 0.36], size: [0.06, 0.06, 0.72], material: walnut}
      - {centre: [0.72, -0.37, 0.36], size: [0.06, 0.06, 0.72], material: walnut}
      - {centre: [-0.72, -0.37, 0.36], size: [0.06, 0.06, 0.72], material: walnut}

  # Two-seater facing +y (towards the table): base, seat and back cushions, back, arms.
  - name: sofa_1
    kind: furniture
    origin: [0.3, -1.7, 0.0]
    yaw_deg: 0
    boxes:
      - {centre: [0.0, 0.05, 0.125], size: [1.7, 0.8, 0.25], material: fabric_blue}    # base
      - {centre: [-0.425, 0.1, 0.335], size: [0.84, 0.7, 0.17], material: cushion_blue}
      - {centre: [0.425, 0.1, 0.335], size: [0.84, 0.7, 0.17], material: cushion_blue}
      - {centre: [0.0, -0.35, 0.425], size: [1.7, 0.2, 0.85], material: fabric_blue}   # back, between the arms
      - {centre: [-0.425, -0.17, 0.63], size: [0.84, 0.16, 0.42], material: cushion_blue}
      - {centre: [0.425, -0.17, 0.63], size: [0.84, 0.16, 0.42], material: cushion_blue}
      - {centre: [-0.95, 0.0, 0.31], size: [0.2, 0.9, 0.62], material: fabric_blue}    # arms
      - {centre: [0.95, 0.0, 0.31], size: [0.2, 0.9, 0.62], material: fabric_blue}

  # Three-seater along the -x side of the table, facing +x.
  - name: sofa_2
    kind: furniture
    origin: [-2.2, 0.4, 0.0]
    yaw_deg: -90
    boxes:
      - {centre: [0.0, 0.05, 0.125], size: [2.2, 0.8, 0.25], material: fabric_olive}   # base
      - {centre: [-0.74, 0.1, 0.335], size: [0.72, 0.7, 0.17], material: cushion_olive}
      - {centre: [0.0, 0.1, 0.335], size: [0.72, 0.7, 0.17], material: cushion_olive}
      - {centre: [0.74, 0.1, 0.335], size: [0.72, 0.7, 0.17], material: cushion_olive}
      - {centre: [0.0, -0.35, 0.425], size: [2.2, 0.2, 0.85], material: fabric_olive}  # back, between the arms
      - {centre: [-0.74, -0.17, 0.63], size: [0.72, 0.16, 0.42], material: cushion_olive}
      - {centre: [0.0, -0.17, 0.63], size: [0.72, 0.16, 0.42], material: cushion_olive}
      - {centre: [0.74, -0.17, 0.63], size: [0.72, 0.16, 0.42], material: cushion_olive}
      - {centre: [-1.2, 0.0, 0.31], size: [0.2, 0.9, 0.62], material: fabric_olive}    # arms
      - {centre: [1.2, 0.0, 0.31], size: [0.2, 0.9, 0.62], material: fabric_olive}

# Where the paper's image-based artefacts appear: geometry in the air over the sofas and the table
# (up to 0.5 m above their tops, 0.85 m and 0.76 m), and the wardrobe's top (1.86 m, above Q).
regions:
  - {name: over_sofa_1,  object: sofa_1,   margin: 0.1, z: [0.0, 1.35]}
  - {name: over_sofa_2,  object: sofa_2,   margin: 0.1, z: [0.0, 1.35]}
  - {name: over_table,   object: table,    margin: 0.1, z: [0.0, 1.26]}
  - {name: wardrobe_top, object: wardrobe, margin: 0.1, z: [1.7, 2.36]}

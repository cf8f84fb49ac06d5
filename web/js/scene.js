// The 3D view: /scene's foxglove.SceneUpdate entities (the drones, the virtual drone), each drawn by
// three.js objects that later messages update in place, the live model (/model) as one mesh, and
// the φ map as a floor texture, in a z-up world. In VR the world is turned to WebXR's y-up at room scale.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { decodeGridField } from './protocol.js';
import { heatColor } from './colormap.js';

const BACKGROUND = 0x15191e;
// The command marker: arrows from p̄v along u_h (red) and u_h' (orange, the virtual drone's colour),
// linear part, as far as 2 s of flight.
const MARKER_SECONDS = 2;
const COMMAND_COLOR = 0xff3b3b, APPLIED_COLOR = 0xff8000;
const FLOOR_Z = 0.03;  // the φ map lies above the floor grid and above the noise of a fused floor

// foxglove.LineType and foxglove.SceneEntityDeletionType, as numbers or as enum names
const LINE_STRIP = 0, LINE_LOOP = 1, LINE_LIST = 2;
const LINE_TYPES = { LINE_STRIP, LINE_LOOP, LINE_LIST };
const DELETE_ALL = 1;
const enumValue = (value, names) => (typeof value === 'string' ? names[value] : value);

function setPose(object, pose) {
  const p = pose?.position, q = pose?.orientation;
  if (p) object.position.set(p.x ?? 0, p.y ?? 0, p.z ?? 0);
  if (q) object.quaternion.set(q.x ?? 0, q.y ?? 0, q.z ?? 0, q.w ?? 1);
}

// Foxglove colours are sRGB in [0, 1]; three.js works in linear sRGB.
function setColor(material, c, fallback = 0xcccccc) {
  if (c) material.color.setRGB(c.r ?? 0, c.g ?? 0, c.b ?? 0, THREE.SRGBColorSpace);
  else material.color.set(fallback);
  material.opacity = c?.a ?? 1;
}

// Whether a colour is see-through: part of a primitive's shape (a material that changes it needs
// recompiling), the colour itself is not.
const transparent = (c) => (c?.a ?? 1) < 1;

const hasVertexColors = (primitive) => (primitive.colors?.length ?? 0) === (primitive.points?.length ?? 0) &&
  (primitive.points?.length ?? 0) > 0;

// A line's points (and per-vertex colours, and indices) into its geometry, whose attributes were
// made for as many.
function fillVertices(geometry, primitive) {
  const points = primitive.points ?? [];
  const positions = geometry.getAttribute('position');
  points.forEach((p, k) => positions.setXYZ(k, p.x ?? 0, p.y ?? 0, p.z ?? 0));
  positions.needsUpdate = true;
  const rgb = geometry.getAttribute('color');
  if (rgb) {
    const color = new THREE.Color();
    primitive.colors.forEach((c, k) => {
      color.setRGB(c.r ?? 0, c.g ?? 0, c.b ?? 0, THREE.SRGBColorSpace);
      rgb.setXYZ(k, color.r, color.g, color.b);
    });
    rgb.needsUpdate = true;
  }
  const indices = primitive.indices ?? [];
  if (indices.length > 0) {
    if (indices.some((i) => !(Number.isInteger(i) && i >= 0 && i < points.length))) {
      throw new Error(`an index of ${indices.length} is outside the ${points.length} points`);
    }
    geometry.index.array.set(indices);
    geometry.index.needsUpdate = true;
  }
  geometry.computeBoundingSphere();  // three.js culls with it: stale bounds would hide a moved line
}

function vertexGeometry(primitive) {
  const points = primitive.points?.length ?? 0;
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3 * points), 3));
  if (hasVertexColors(primitive)) geometry.setAttribute('color', new THREE.BufferAttribute(new Float32Array(3 * points), 3));
  const indices = primitive.indices?.length ?? 0;
  if (indices > 0) geometry.setIndex(new THREE.BufferAttribute(new Uint32Array(indices), 1));
  return geometry;
}

const unitBox = new THREE.BoxGeometry(1, 1, 1);

// How each primitive kind the server sends is drawn: `shape` is what a three.js object cannot
// change in place (a different shape builds a new object), `build` makes the object for a shape
// and `update` sets everything else (pose, size, colour, points) on it, on every message.
const PRIMITIVES = {
  cubes: {
    shape: (cube) => `${transparent(cube.color)}`,
    build: (cube) => new THREE.Mesh(unitBox, new THREE.MeshLambertMaterial({ transparent: transparent(cube.color) })),
    update: (mesh, cube) => {
      setPose(mesh, cube.pose);
      mesh.scale.set(cube.size?.x ?? 0.1, cube.size?.y ?? 0.1, cube.size?.z ?? 0.1);
      setColor(mesh.material, cube.color);
    },
  },
  lines: {
    shape: (line) => [enumValue(line.type, LINE_TYPES), line.points?.length ?? 0, line.indices?.length ?? 0,
      hasVertexColors(line), transparent(line.color)].join('/'),
    build: (line) => {
      const material = new THREE.LineBasicMaterial({ transparent: transparent(line.color), vertexColors: hasVertexColors(line) });
      const type = enumValue(line.type, LINE_TYPES);
      const Kind = type === LINE_LIST ? THREE.LineSegments : type === LINE_LOOP ? THREE.LineLoop : THREE.Line;
      return new Kind(vertexGeometry(line), material);
    },
    update: (object, line) => {
      setPose(object, line.pose);
      fillVertices(object.geometry, line);
      if (object.material.vertexColors) object.material.color.set(0xffffff);
      else setColor(object.material, line.color);
    },
  },
  // A foxglove arrow points along its pose's +x: a shaft, then a cone.
  arrows: {
    shape: (arrow) => [arrow.shaft_length, arrow.shaft_diameter, arrow.head_length, arrow.head_diameter,
      transparent(arrow.color)].join('/'),
    build: (arrow) => {
      const shaftLength = arrow.shaft_length ?? 0.3;
      const headLength = arrow.head_length ?? 0.1;
      const shaftRadius = 0.5 * (arrow.shaft_diameter ?? 0.03);
      const material = new THREE.MeshLambertMaterial({ transparent: transparent(arrow.color) });
      const shaft = new THREE.Mesh(new THREE.CylinderGeometry(shaftRadius, shaftRadius, shaftLength, 12), material);
      shaft.position.y = 0.5 * shaftLength;
      const head = new THREE.Mesh(new THREE.ConeGeometry(0.5 * (arrow.head_diameter ?? 0.08), headLength, 16), material);
      head.position.y = shaftLength + 0.5 * headLength;
      const alongY = new THREE.Group();
      alongY.add(shaft, head);
      alongY.rotation.z = -Math.PI / 2;  // the cylinder and cone are built along +y; turn +y onto +x
      const object = new THREE.Group();
      object.add(alongY);
      object.userData.material = material;
      return object;
    },
    update: (object, arrow) => {
      setPose(object, arrow.pose);
      setColor(object.userData.material, arrow.color);
    },
  },
};

// The shape of a whole entity: its primitives' shapes, kind by kind.
function entityShape(entity) {
  return Object.entries(PRIMITIVES)
    .map(([key, kind]) => `${key}:${(entity[key] ?? []).map(kind.shape).join(',')}`).join(';');
}

function disposeTree(object) {
  const materials = new Set();
  object.traverse((child) => {
    if (child.geometry && child.geometry !== unitBox) child.geometry.dispose();
    if (child.material) materials.add(child.material);
  });
  for (const material of materials) material.dispose();
}

// sRGB byte → linear [0, 1], for the model's vertex colours.
const SRGB_TO_LINEAR = Float32Array.from({ length: 256 },
  (_, k) => new THREE.Color().setRGB(k / 255, 0, 0, THREE.SRGBColorSpace).r);

// An arrow drawn over the scene (no depth test), so that it shows through the drones and the model.
// The applied command's is wider and drawn later: where u_h' = u_h it hides the command's.
class MarkerArrow {
  constructor(color, radius, renderOrder) {
    this.material = new THREE.MeshBasicMaterial({ color, depthTest: false, transparent: true });
    this.shaft = new THREE.Mesh(new THREE.CylinderGeometry(radius, radius, 1, 8), this.material);
    this.head = new THREE.Mesh(new THREE.ConeGeometry(2.5 * radius, 1, 12), this.material);
    this.group = new THREE.Group();
    this.group.add(this.shaft, this.head);
    for (const mesh of [this.shaft, this.head]) mesh.renderOrder = renderOrder;
    this.group.visible = false;
  }

  // From `position` along the linear part of u, as long as `seconds` of flight; returns the length
  // (m, 0 when hidden).
  place(position, u, seconds) {
    const v = new THREE.Vector3(Number(u?.[0]), Number(u?.[1]), Number(u?.[2]));
    const length = seconds * v.length();
    this.group.visible = Number.isFinite(length) && length > 1e-3 && Array.isArray(position);
    if (!this.group.visible) return 0;
    const head = Math.min(0.15, 0.4 * length);
    this.shaft.scale.y = length - head;
    this.shaft.position.y = 0.5 * (length - head);
    this.head.scale.y = head;
    this.head.position.y = length - 0.5 * head;
    this.group.position.set(position[0], position[1], position[2]);
    this.group.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), v.normalize());  // built along +y
    return length;
  }
}

export class SceneView {
  constructor(canvas) {
    this.canvas = canvas;
    this.renderer = new THREE.WebGLRenderer({ canvas, antialias: false });
    this.renderer.setPixelRatio(window.devicePixelRatio);
    this.renderer.xr.enabled = true;

    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(BACKGROUND);
    this.world = new THREE.Group();  // z up; turned to y up in VR
    this.scene.add(this.world);

    this.camera = new THREE.PerspectiveCamera(50, 1, 0.05, 200);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(6, -7, 6);
    this.controls = new OrbitControls(this.camera, canvas);
    this.controls.target.set(0, 0, 1);
    this.controls.update();

    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x404050, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.6);
    sun.position.set(3, -5, 8);
    this.scene.add(sun);

    const floor = new THREE.GridHelper(20, 40, 0x55606c, 0x323a44);
    floor.rotation.x = Math.PI / 2;  // GridHelper lies in x–z
    this.world.add(floor);
    this.world.add(new THREE.AxesHelper(0.5));

    this.commandArrow = new MarkerArrow(COMMAND_COLOR, 0.03, 10);
    this.appliedArrow = new MarkerArrow(APPLIED_COLOR, 0.045, 11);
    this.world.add(this.commandArrow.group, this.appliedArrow.group);

    this.entities = new Map();  // entity id → {shape, group, objects: [[primitive kind, object]]}
    this.model = new THREE.Mesh(new THREE.BufferGeometry(), new THREE.MeshLambertMaterial({
      color: 0xcccccc, side: THREE.DoubleSide,
    }));
    this.model.visible = false;
    this.world.add(this.model);
    this.shown = { model: true, phi: true };
    this.phi = null;            // {mesh, texture, columns, rows}
    this.phiMax = 0;
    this.resize();
  }

  resize() {
    const width = this.canvas.clientWidth || window.innerWidth;
    const height = this.canvas.clientHeight || window.innerHeight;
    if (this.renderer.xr.isPresenting) return;
    this.renderer.setSize(width, height, false);
    this.camera.aspect = width / height;
    this.camera.updateProjectionMatrix();
  }

  // Room scale around the user in VR: world z up → WebXR y up, world origin at the user's floor.
  setImmersive(immersive) {
    this.world.rotation.x = immersive ? -Math.PI / 2 : 0;
  }

  // A foxglove.SceneUpdate: deletions first, then each entity replaces the one with its id.
  applySceneUpdate(update) {
    for (const deletion of update.deletions ?? []) {
      if (enumValue(deletion.type, { MATCHING_ID: 0, ALL: DELETE_ALL }) === DELETE_ALL) {
        for (const id of [...this.entities.keys()]) this.removeEntity(id);
      } else {
        this.removeEntity(deletion.id);
      }
    }
    for (const entity of update.entities ?? []) this.setEntity(entity);
  }

  // An entity of the same shape as the one drawn under its id updates those objects in place
  // (poses, sizes, colours, points); another shape replaces them.
  setEntity(entity) {
    const shape = entityShape(entity);
    let drawn = this.entities.get(entity.id);
    if (drawn?.shape !== shape) {
      this.removeEntity(entity.id);
      const group = new THREE.Group();
      group.name = entity.id;
      const objects = [];
      for (const [key, kind] of Object.entries(PRIMITIVES)) {
        for (const primitive of entity[key] ?? []) objects.push([kind, kind.build(primitive)]);
      }
      group.add(...objects.map(([, object]) => object));
      drawn = { shape, group, objects };
      this.entities.set(entity.id, drawn);
      this.world.add(group);
    }
    const primitives = Object.keys(PRIMITIVES).flatMap((key) => entity[key] ?? []);
    drawn.objects.forEach(([kind, object], k) => kind.update(object, primitives[k]));
  }

  removeEntity(id) {
    const drawn = this.entities.get(id);
    if (!drawn) return;
    this.world.remove(drawn.group);
    disposeTree(drawn.group);
    this.entities.delete(id);
  }

  // The live model (decodeMesh's arrays): one mesh object whose geometry is refilled in place while
  // the counts stay, and replaced (the old one disposed) when they change.
  setModel({ positions, colors, indices }) {
    const model = this.model;
    const old = model.geometry;
    const same = old.getAttribute('position')?.count === positions.length / 3 && old.index?.count === indices.length &&
      Boolean(old.getAttribute('color')) === Boolean(colors);
    const geometry = same ? old : new THREE.BufferGeometry();
    if (same) {
      old.getAttribute('position').array.set(positions);
      old.index.array.set(indices);
    } else {
      geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(positions.length), 3));
      if (colors) geometry.setAttribute('color', new THREE.BufferAttribute(new Float32Array(colors.length), 3));
      geometry.setIndex(new THREE.BufferAttribute(new Uint32Array(indices.length), 1));
      geometry.getAttribute('position').array.set(positions);
      geometry.index.array.set(indices);
    }
    if (colors) {
      const rgb = geometry.getAttribute('color').array;
      for (let k = 0; k < colors.length; ++k) rgb[k] = SRGB_TO_LINEAR[colors[k]];
      geometry.getAttribute('color').needsUpdate = true;
    }
    geometry.getAttribute('position').needsUpdate = true;
    geometry.index.needsUpdate = true;
    geometry.computeVertexNormals();
    geometry.computeBoundingSphere();
    if (!same) {
      model.geometry = geometry;
      old.dispose();
    }
    if (model.material.vertexColors !== Boolean(colors)) {
      model.material.vertexColors = Boolean(colors);
      model.material.color.set(colors ? 0xffffff : 0xcccccc);
      model.material.needsUpdate = true;
    }
    model.visible = this.shown.model && this.hasModel();
  }

  hasModel() {
    return (this.model.geometry.index?.count ?? 0) > 0;
  }

  // What the view holds, for the browser tests, after drawing a frame (so that what was replaced
  // since the last one is uploaded or freed): the renderer's GPU geometries and textures, its shader
  // programs, the distinct geometries and materials in the world, and per entity the ids of its
  // three.js objects, geometries and materials (equal over two calls: updated in place) and the
  // position of its first object.
  census() {
    this.render();
    const ids = (group) => {
      const objects = [], geometries = new Set(), materials = new Set();
      group.traverse((child) => {
        objects.push(child.uuid);
        if (child.geometry) geometries.add(child.geometry.uuid);
        if (child.material) materials.add(child.material.uuid);
      });
      return { objects, geometries: [...geometries], materials: [...materials] };
    };
    const entities = Object.fromEntries([...this.entities].map(([id, drawn]) => [id, {
      ...ids(drawn.group), position: drawn.objects[0]?.[1].position.toArray() ?? null,
    }]));
    entities.model = { ...ids(this.model), vertices: this.model.geometry.getAttribute('position')?.count ?? 0 };
    if (this.phi) entities.phi = { ...ids(this.phi.anchor), texture: this.phi.texture.uuid };
    const world = ids(this.world);
    const { memory, programs } = this.renderer.info;
    return {
      gpuGeometries: memory.geometries, gpuTextures: memory.textures, programs: programs?.length ?? 0,
      geometries: world.geometries.length, materials: world.materials.length, entities,
    };
  }

  // The operator's command u_h and the applied command u_h' as arrows from the virtual drone at
  // `position`: where u_h' falls short of u_h, the command's red arrow reaches past the applied
  // one. Returns the arrows' lengths (m, 0 when hidden).
  setCommandMarker(position, command, applied) {
    return {
      command: this.commandArrow.place(position, command, MARKER_SECONDS),
      applied: this.appliedArrow.place(position, applied, MARKER_SECONDS),
    };
  }

  // Shows or hides the live model ('model') or the φ map ('phi').
  show(layer, visible) {
    this.shown[layer] = visible;
    if (layer === 'model') this.model.visible = visible && this.hasModel();
    if (layer === 'phi' && this.phi) this.phi.anchor.visible = visible;
  }

  // A foxglove.Grid of φ (field `phi`) drawn on the floor in the figures' colormap (heatColor),
  // which spans [0, the largest φ seen].
  setImportance(grid) {
    const { columns, rows, values } = decodeGridField(grid, 'phi');
    let min = Infinity;
    for (const v of values) {
      if (!Number.isFinite(v)) continue;
      if (v > this.phiMax) this.phiMax = v;
      if (v < min) min = v;
    }
    const scale = this.phiMax > 0 ? 1 / this.phiMax : 0;
    if (!this.phi || this.phi.columns !== columns || this.phi.rows !== rows) this.createPhiMesh(columns, rows);
    const data = this.phi.texture.image.data;
    for (let k = 0; k < values.length; ++k) {
      const [r, g, b] = heatColor(values[k] * scale);
      data[4 * k] = 255 * r; data[4 * k + 1] = 255 * g; data[4 * k + 2] = 255 * b; data[4 * k + 3] = 255;
    }
    this.phi.texture.needsUpdate = true;
    const width = columns * (grid.cell_size?.x ?? 1);
    const height = rows * (grid.cell_size?.y ?? 1);
    const anchor = this.phi.anchor;
    setPose(anchor, grid.pose);
    anchor.position.z = FLOOR_Z;
    this.phi.mesh.scale.set(width, height, 1);
    this.phi.mesh.position.set(0.5 * width, 0.5 * height, 0);  // the grid's origin is its corner
    return { min, max: this.phiMax };
  }

  createPhiMesh(columns, rows) {
    if (this.phi) {
      this.world.remove(this.phi.anchor);
      disposeTree(this.phi.anchor);
      this.phi.texture.dispose();
    }
    // Row 0 of the grid is at its origin (lowest y): the texture's first row is at v = 0.
    const texture = new THREE.DataTexture(new Uint8Array(4 * columns * rows), columns, rows);
    texture.colorSpace = THREE.SRGBColorSpace;
    texture.magFilter = THREE.NearestFilter;
    const material = new THREE.MeshBasicMaterial({ map: texture, transparent: true, opacity: 0.75, depthWrite: false });
    const mesh = new THREE.Mesh(new THREE.PlaneGeometry(1, 1), material);
    const anchor = new THREE.Group();
    anchor.visible = this.shown.phi;
    anchor.add(mesh);
    this.world.add(anchor);
    this.phi = { mesh, texture, anchor, columns, rows };
  }

  render() {
    if (!this.renderer.xr.isPresenting) this.controls.update();
    this.renderer.render(this.scene, this.camera);
  }
}

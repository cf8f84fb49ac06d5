// The 3D view: foxglove.SceneUpdate entities (drones, the virtual drone, the live mesh) and the φ
// map as a floor texture, in a z-up world. In VR the world is turned to WebXR's y-up at room scale.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { decodeGridField } from './protocol.js';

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
function toColor(c, fallback = 0xcccccc) {
  if (!c) return new THREE.Color(fallback);
  return new THREE.Color().setRGB(c.r ?? 0, c.g ?? 0, c.b ?? 0, THREE.SRGBColorSpace);
}

function materialOptions(c) {
  const a = c?.a ?? 1;
  return { color: toColor(c), transparent: a < 1, opacity: a };
}

// A primitive's points as a geometry: positions, per-vertex colours when there is one per point,
// and its indices when it has any.
function vertexArrays(primitive) {
  const points = primitive.points ?? [];
  const colors = primitive.colors ?? [];
  const positions = new Float32Array(3 * points.length);
  const perVertex = colors.length === points.length && points.length > 0;
  const rgb = perVertex ? new Float32Array(3 * points.length) : null;
  const color = new THREE.Color();
  points.forEach((p, k) => {
    positions[3 * k] = p.x ?? 0; positions[3 * k + 1] = p.y ?? 0; positions[3 * k + 2] = p.z ?? 0;
    if (rgb) {
      const c = colors[k];
      color.setRGB(c.r ?? 0, c.g ?? 0, c.b ?? 0, THREE.SRGBColorSpace);
      rgb[3 * k] = color.r; rgb[3 * k + 1] = color.g; rgb[3 * k + 2] = color.b;
    }
  });
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
  if (rgb) geometry.setAttribute('color', new THREE.BufferAttribute(rgb, 3));
  const indices = primitive.indices ?? [];
  if (indices.length > 0) {
    if (indices.some((i) => !(i >= 0 && i < points.length))) {
      throw new Error(`an index of ${indices.length} is outside the ${points.length} points`);
    }
    const IndexArray = points.length > 65535 ? Uint32Array : Uint16Array;
    geometry.setIndex(new THREE.BufferAttribute(IndexArray.from(indices), 1));
  }
  return { geometry, perVertex };
}

const unitBox = new THREE.BoxGeometry(1, 1, 1);
const unitSphere = new THREE.SphereGeometry(0.5, 16, 12);

function buildCube(cube) {
  const mesh = new THREE.Mesh(unitBox, new THREE.MeshLambertMaterial(materialOptions(cube.color)));
  setPose(mesh, cube.pose);
  mesh.scale.set(cube.size?.x ?? 0.1, cube.size?.y ?? 0.1, cube.size?.z ?? 0.1);
  return mesh;
}

function buildSphere(sphere) {
  const mesh = new THREE.Mesh(unitSphere, new THREE.MeshLambertMaterial(materialOptions(sphere.color)));
  setPose(mesh, sphere.pose);
  mesh.scale.set(sphere.size?.x ?? 0.1, sphere.size?.y ?? 0.1, sphere.size?.z ?? 0.1);
  return mesh;
}

function buildLine(line) {
  const { geometry, perVertex } = vertexArrays(line);
  const material = new THREE.LineBasicMaterial({ ...materialOptions(line.color), vertexColors: perVertex });
  if (perVertex) material.color.set(0xffffff);
  const type = enumValue(line.type, LINE_TYPES);
  const object = type === LINE_LIST ? new THREE.LineSegments(geometry, material)
    : type === LINE_LOOP ? new THREE.LineLoop(geometry, material)
      : new THREE.Line(geometry, material);
  setPose(object, line.pose);
  return object;
}

// A foxglove arrow points along its pose's +x: a shaft, then a cone.
function buildArrow(arrow) {
  const shaftLength = arrow.shaft_length ?? 0.3;
  const headLength = arrow.head_length ?? 0.1;
  const material = new THREE.MeshLambertMaterial(materialOptions(arrow.color));
  const shaft = new THREE.Mesh(
    new THREE.CylinderGeometry(0.5 * (arrow.shaft_diameter ?? 0.03), 0.5 * (arrow.shaft_diameter ?? 0.03), shaftLength, 12),
    material);
  shaft.position.y = 0.5 * shaftLength;
  const head = new THREE.Mesh(new THREE.ConeGeometry(0.5 * (arrow.head_diameter ?? 0.08), headLength, 16), material);
  head.position.y = shaftLength + 0.5 * headLength;
  const alongY = new THREE.Group();
  alongY.add(shaft, head);
  alongY.rotation.z = -Math.PI / 2;  // the cylinder and cone are built along +y; turn +y onto +x
  const object = new THREE.Group();
  object.add(alongY);
  setPose(object, arrow.pose);
  return object;
}

function buildTriangles(list) {
  const { geometry, perVertex } = vertexArrays(list);
  geometry.computeVertexNormals();
  const material = new THREE.MeshLambertMaterial({
    ...materialOptions(list.color), vertexColors: perVertex, side: THREE.DoubleSide,
  });
  if (perVertex) material.color.set(0xffffff);
  const mesh = new THREE.Mesh(geometry, material);
  setPose(mesh, list.pose);
  return mesh;
}

const BUILDERS = {
  cubes: buildCube, spheres: buildSphere, lines: buildLine, arrows: buildArrow, triangles: buildTriangles,
};

function disposeTree(object) {
  object.traverse((child) => {
    if (child.geometry && child.geometry !== unitBox && child.geometry !== unitSphere) child.geometry.dispose();
    if (child.material) child.material.dispose();
  });
}

// φ → colour: blue (low) through cyan, green and yellow to red (high).
const RAMP = [[0, 0, 1], [0, 1, 1], [0, 1, 0], [1, 1, 0], [1, 0, 0]];
export function rampColor(t) {
  const x = Math.min(1, Math.max(0, Number.isFinite(t) ? t : 0)) * (RAMP.length - 1);
  const i = Math.min(RAMP.length - 2, Math.floor(x));
  const f = x - i;
  return RAMP[i].map((a, k) => a + f * (RAMP[i + 1][k] - a));
}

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

    this.entities = new Map();  // entity id → Group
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

  setEntity(entity) {
    this.removeEntity(entity.id);
    const group = new THREE.Group();
    group.name = entity.id;
    for (const [key, build] of Object.entries(BUILDERS)) {
      for (const primitive of entity[key] ?? []) group.add(build(primitive));
    }
    group.visible = entity.id !== 'model' || this.shown.model;
    this.entities.set(entity.id, group);
    this.world.add(group);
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
    if (layer === 'model' && this.entities.has('model')) this.entities.get('model').visible = visible;
    if (layer === 'phi' && this.phi) this.phi.anchor.visible = visible;
  }

  removeEntity(id) {
    const group = this.entities.get(id);
    if (!group) return;
    this.world.remove(group);
    disposeTree(group);
    this.entities.delete(id);
  }

  // A foxglove.Grid of φ (field `phi`) drawn on the floor; colours span [0, the largest φ seen].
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
      const [r, g, b] = rampColor(values[k] * scale);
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

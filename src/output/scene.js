// The 3-D scene shared by the viewer `mmrl play` writes and the page `mmrl serve` serves
// (spliced into each page's script, after three.js): the stage (renderer, camera, orbit
// controls, lights, ground), the boxes, the body, and the overlays drawn over them.
// World: metres, Y up; recorded ground points are [x, z].

const V3 = (x, y, z) => new THREE.Vector3(x, y, z);
const ground = (p, y) => V3(p[0], y, p[1]); // a recorded (x, z) ground point at height y
const BACKGROUND = 0x1b1f25;
const BOX_HEIGHT = 0.8;
// Below this rate the page drops shadows, then resolution, rather than stutter.
const MIN_FPS = 30;

// ---- the stage ----
// `shadows`: true or false forces them; undefined lets the frame rate decide.
function makeStage(canvas, shadows) {
  // Multisampling costs a software renderer (SwiftShader, llvmpipe) more than anything else.
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: !softwareRendering(), preserveDrawingBuffer: true });
  renderer.setPixelRatio(devicePixelRatio);
  renderer.setClearColor(BACKGROUND);
  renderer.shadowMap.enabled = shadows !== false;
  renderer.shadowMap.type = THREE.PCFShadowMap;
  const scene = new THREE.Scene();
  scene.fog = new THREE.Fog(BACKGROUND, 40, 120);
  const camera = new THREE.PerspectiveCamera(50, 1, 0.1, 600);
  const controls = new THREE_ORBIT.OrbitControls(camera, canvas);
  controls.maxPolarAngle = 1.54; // never under the ground
  controls.minDistance = 1;
  controls.maxDistance = 300;
  const stage = { renderer, scene, camera, controls, canvas, forced: shadows, frames: [], level: shadows === false ? 1 : 0 };
  addLights(stage);
  addGround(stage);
  stage.overlay = new Overlay(scene, false);
  stage.onTop = new Overlay(scene, true);
  return stage;
}
// Whether WebGL here is drawn on the CPU.
function softwareRendering() {
  const gl = document.createElement("canvas").getContext("webgl2");
  const info = gl && gl.getExtension("WEBGL_debug_renderer_info");
  const name = info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : "";
  return /swiftshader|llvmpipe|software/i.test(name);
}

// A sky-and-ground fill and a sun whose shadow box follows the camera's target.
function addLights(stage) {
  stage.scene.add(new THREE.HemisphereLight(0xdfe8ff, 0x3a3328, 1.1));
  const sun = new THREE.DirectionalLight(0xffffff, 2.6);
  sun.castShadow = stage.renderer.shadowMap.enabled;
  sun.shadow.mapSize.set(1024, 1024);
  sun.shadow.radius = 4;
  sun.shadow.bias = -0.0005;
  sun.shadow.normalBias = 0.02;
  stage.scene.add(sun, sun.target);
  stage.sun = sun;
}

// The ground, lit and shadowed, with the 1 m grid (5 m lines brighter) and the world axes.
function addGround(stage) {
  const floor = new THREE.Mesh(new THREE.PlaneGeometry(1000, 1000), new THREE.MeshLambertMaterial({ color: 0x1d2128 }));
  floor.rotation.x = -Math.PI / 2;
  floor.receiveShadow = true;
  stage.scene.add(floor);
  // The grid is thin strips rather than GL lines, which a software renderer may drop. It
  // is drawn straight after the floor and over it, without depth (a depth buffer is too
  // coarse for marks a millimetre above the ground); whatever stands on the ground is drawn
  // later, over it.
  floor.renderOrder = -2;
  const minor = gridMesh(1, 0.012, 0x3a424e), major = gridMesh(5, 0.022, 0x4e596a);
  minor.position.y = 0.001;
  major.position.y = 0.002;
  stage.scene.add(minor, major);
  stage.grid = [minor, major];
}

// Strips `width` wide every `step` metres over 60 x 60 m, as one mesh.
function gridMesh(step, width, color) {
  const o = new Overlay(null, false), c = rgba(color), h = 30;
  for (let k = -h; k <= h; k += step) {
    o.ribbon([V3(k, 0, -h), V3(k, 0, h)], width, c);
    o.ribbon([V3(-h, 0, k), V3(h, 0, k)], width, c);
  }
  o.commit();
  o.mesh.material.depthTest = false;
  o.mesh.material.transparent = false;
  o.mesh.renderOrder = -1;
  return o.mesh;
}

// Fits the canvas to its box.
function resizeStage(stage) {
  const r = stage.canvas.getBoundingClientRect();
  const w = Math.max(1, r.width), h = Math.max(1, r.height);
  stage.renderer.setSize(w, h, false);
  stage.camera.aspect = w / h;
  stage.camera.updateProjectionMatrix();
}

// Puts the camera `dist` from `target` at `yaw` (about Y, from +Z) and `pitch` (up).
function placeCamera(stage, target, yaw, pitch, dist) {
  const cp = Math.cos(pitch);
  stage.controls.target.copy(target);
  stage.camera.position.set(target.x + dist * cp * Math.sin(yaw), target.y + dist * Math.sin(pitch), target.z + dist * cp * Math.cos(yaw));
  stage.controls.update();
}

// Moves the camera's target to `target`, keeping the view around it (following).
function follow(stage, target) {
  const delta = target.clone().sub(stage.controls.target);
  stage.controls.target.add(delta);
  stage.camera.position.add(delta);
}

// Draws a frame: the grid and the sun's shadow box move with the target; the rate is
// watched and the page degraded when it is too slow.
function renderStage(stage) {
  const c = stage.controls;
  c.update();
  const t = c.target, dist = stage.camera.position.distanceTo(t);
  for (const g of stage.grid) g.position.set(Math.round(t.x / 5) * 5, g.position.y, Math.round(t.z / 5) * 5);
  stage.scene.fog.near = dist + 5;
  stage.scene.fog.far = dist + 32;
  const reach = Math.min(30, Math.max(6, dist * 0.7));
  const cam = stage.sun.shadow.camera;
  if (cam.right !== reach) {
    cam.left = -reach; cam.right = reach; cam.top = reach; cam.bottom = -reach;
    cam.updateProjectionMatrix();
  }
  stage.sun.target.position.set(t.x, 0, t.z);
  stage.sun.position.set(t.x + 6, 14, t.z + 4);
  stage.overlay.commit();
  stage.onTop.commit();
  stage.renderer.render(stage.scene, stage.camera);
  watchRate(stage, performance.now());
}

// The steps the page takes down when it is too slow: shadows off, then half and a third of
// the resolution.
const LEVELS = [{ shadows: true, scale: 1 }, { shadows: false, scale: 1 }, { shadows: false, scale: 0.5 }, { shadows: false, scale: 0.33 }];
// Keeps the last second of frame times; while the rate stays under MIN_FPS the page goes a
// level down (shadows forced on or off by the page's address stay as they are).
function watchRate(stage, now) {
  const f = stage.frames;
  f.push(now);
  while (f.length > 2 && now - f[0] > 1000) f.shift();
  if (f.length < 2 || now - f[0] < 900) return;
  stage.fps = (f.length - 1) * 1000 / (now - f[0]);
  document.documentElement.setAttribute("data-fps", stage.fps.toFixed(1));
  document.documentElement.setAttribute("data-shadows", String(stage.renderer.shadowMap.enabled));
  document.documentElement.setAttribute("data-resolution", String(LEVELS[stage.level].scale));
  if (stage.fps >= MIN_FPS || stage.forced !== undefined || stage.level + 1 >= LEVELS.length) return;
  stage.level += 1;
  const level = LEVELS[stage.level];
  if (stage.renderer.shadowMap.enabled !== level.shadows) setShadows(stage, level.shadows);
  stage.renderer.setPixelRatio(devicePixelRatio * level.scale);
  resizeStage(stage);
  f.length = 0; // measure afresh
}

function setShadows(stage, on) {
  stage.renderer.shadowMap.enabled = on;
  stage.sun.castShadow = on;
  stage.scene.traverse(o => { if (o.material) o.material.needsUpdate = true; });
}

// The ground point [x, z] under the canvas pixel (x, y), or null above the horizon.
function groundAt(stage, x, y) {
  const r = stage.canvas.getBoundingClientRect();
  const ndc = new THREE.Vector2(2 * x / r.width - 1, 1 - 2 * y / r.height);
  const ray = new THREE.Raycaster();
  ray.setFromCamera(ndc, stage.camera);
  const d = ray.ray.direction, o = ray.ray.origin;
  if (d.y >= -1e-6) return null;
  const s = -o.y / d.y;
  return [o.x + s * d.x, o.z + s * d.z];
}
// The page pixel of world point `p`.
function pixelOf(stage, p) {
  stage.camera.updateMatrixWorld();
  const v = p.clone().project(stage.camera), r = stage.canvas.getBoundingClientRect();
  return [r.left + (v.x + 1) / 2 * r.width, r.top + (1 - v.y) / 2 * r.height];
}

// ---- overlays: flat shapes rebuilt every frame, one draw call each ----
class Overlay {
  // `onTop`: drawn over everything (no depth test), as the query and the sensor are.
  constructor(scene, onTop) {
    this.positions = []; this.colors = [];
    this.geometry = new THREE.BufferGeometry();
    const material = new THREE.MeshBasicMaterial({ vertexColors: true, transparent: true, side: THREE.DoubleSide,
      depthWrite: false, depthTest: !onTop, polygonOffset: true, polygonOffsetFactor: -2, polygonOffsetUnits: -2 });
    this.mesh = new THREE.Mesh(this.geometry, material);
    this.mesh.frustumCulled = false;
    this.mesh.renderOrder = onTop ? 10 : 5;
    if (scene) scene.add(this.mesh);
  }
  // A triangle of world points, colour [r, g, b, a] in 0..1.
  tri(a, b, c, color) {
    for (const p of [a, b, c]) { this.positions.push(p.x, p.y, p.z); this.colors.push(...color); }
  }
  quad(a, b, c, d, color) { this.tri(a, b, c, color); this.tri(a, c, d, color); }
  // A line on the ground through world points, `width` metres wide.
  ribbon(points, width, color) {
    for (let i = 0; i + 1 < points.length; i++) {
      const a = points[i], b = points[i + 1];
      const dx = b.x - a.x, dz = b.z - a.z, len = Math.hypot(dx, dz);
      if (len < 1e-6) continue;
      const sx = -dz / len * width / 2, sz = dx / len * width / 2;
      this.quad(V3(a.x + sx, a.y, a.z + sz), V3(b.x + sx, b.y, b.z + sz), V3(b.x - sx, b.y, b.z - sz), V3(a.x - sx, a.y, a.z - sz), color);
    }
  }
  ring(center, radius, width, color, n = 40) {
    const pts = [];
    for (let i = 0; i <= n; i++) {
      const a = 2 * Math.PI * i / n;
      pts.push(V3(center.x + radius * Math.cos(a), center.y, center.z + radius * Math.sin(a)));
    }
    this.ribbon(pts, width, color);
  }
  disc(center, radius, color, n = 40) {
    for (let i = 0; i < n; i++) {
      const a = 2 * Math.PI * i / n, b = 2 * Math.PI * (i + 1) / n;
      this.tri(center, V3(center.x + radius * Math.cos(a), center.y, center.z + radius * Math.sin(a)),
        V3(center.x + radius * Math.cos(b), center.y, center.z + radius * Math.sin(b)), color);
    }
  }
  // A goal's flag: a pole of 1.6 m (two crossed strips, so it shows from any side), a pennant.
  flag(base, color) {
    const w = 0.025, top = base.y + 1.6;
    this.quad(V3(base.x - w, base.y, base.z), V3(base.x + w, base.y, base.z), V3(base.x + w, top, base.z), V3(base.x - w, top, base.z), color);
    this.quad(V3(base.x, base.y, base.z - w), V3(base.x, base.y, base.z + w), V3(base.x, top, base.z + w), V3(base.x, top, base.z - w), color);
    this.tri(V3(base.x, top, base.z), V3(base.x + 0.35, top - 0.12, base.z), V3(base.x, top - 0.24, base.z), color);
  }
  // Hands what was drawn since the last commit to the GPU, and starts afresh.
  commit() {
    this.geometry.setAttribute("position", new THREE.Float32BufferAttribute(this.positions, 3));
    this.geometry.setAttribute("color", new THREE.Float32BufferAttribute(this.colors, 4));
    this.positions = []; this.colors = [];
  }
}
// "#rrggbb" and an alpha as [r, g, b, a].
function rgba(hex, alpha = 1) {
  const c = new THREE.Color(hex);
  return [c.r, c.g, c.b, alpha];
}

// The square the boxes live in, and the world axes at the origin (+x red, +z blue).
function drawArea(stage, area) {
  const o = stage.overlay;
  o.ribbon([V3(0, 0.004, 0), V3(1, 0.004, 0)], 0.04, rgba("#b85450"));
  o.ribbon([V3(0, 0.004, 0), V3(0, 0.004, 1)], 0.04, rgba("#5078b8"));
  if (!area) return;
  const h = area.area_size / 2, c = area.area_center;
  const corners = [[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]].map(([x, z]) => V3(c[0] + x, 0.004, c[1] + z));
  o.ribbon(corners, 0.08, rgba("#6b5a3a"));
}

// A path to follow (`points`: ground [x, z]) drawn on the ground: grey up to point `walked`
// (exclusive), `color` from there on.
function drawWay(stage, points, walked, color) {
  const p = points.map(q => ground(q, 0.012));
  stage.overlay.ribbon(p.slice(0, Math.min(walked + 1, p.length)), 0.04, rgba("#96a0af", 0.5));
  stage.overlay.ribbon(p.slice(Math.max(0, walked)), 0.06, rgba(color));
}
// The index of the point of `points` nearest `at` ([x, z]) among the `window` points from
// `from` on: how far along a path a character has come, searched forward only.
function nearestAhead(points, at, from, window) {
  let best = from, bestD = Infinity;
  for (let i = from; i < Math.min(points.length, from + window); i++) {
    const d = Math.hypot(points[i][0] - at[0], points[i][1] - at[1]);
    if (d < bestD) { bestD = d; best = i; }
  }
  return best;
}

// ---- boxes: one instanced mesh ----
function makeBoxes(stage, area) {
  const geometry = new THREE.BoxGeometry(1, 1, 1).translate(0, 0.5, 0);
  const material = new THREE.MeshLambertMaterial({ color: 0x9a7150 });
  const mesh = new THREE.InstancedMesh(geometry, material, area.axes.length);
  mesh.castShadow = mesh.receiveShadow = true;
  mesh.frustumCulled = false;
  stage.scene.add(mesh);
  return { mesh, area, matrix: new THREE.Matrix4(), turn: new THREE.Quaternion() };
}
// Box `i` of the area at `centers[i]` ([x, z]), for every box.
function placeBoxes(boxes, centers) {
  const { mesh, area, matrix, turn } = boxes;
  centers.forEach((c, i) => {
    const ax = area.axes[i], he = area.half_extents[i];
    turn.setFromAxisAngle(THREE.Object3D.DEFAULT_UP, Math.atan2(-ax[1], ax[0]));
    matrix.compose(V3(c[0], 0, c[1]), turn, V3(2 * he[0], BOX_HEIGHT, 2 * he[1]));
    mesh.setMatrixAt(i, matrix);
  });
  mesh.instanceMatrix.needsUpdate = true;
}

// ---- the body ----
const SIDE_COLOURS = [0xd9dee6, 0x5fa8ff, 0xffa64d];
// The meshes of `body` (src/output/body.rs), shaped at joint positions `P`.
function makeBody(stage, body, P) {
  const materials = SIDE_COLOURS.map(color => new THREE.MeshLambertMaterial({ color }));
  const group = new THREE.Group();
  const bones = body.bones.map(b => {
    const length = Math.max(1e-3, P[b.parent].distanceTo(P[b.child]));
    const mesh = new THREE.Mesh(new THREE.CapsuleGeometry(b.radius, length, 6, 16), materials[b.side]);
    mesh.castShadow = true;
    group.add(mesh);
    return { ...b, length, mesh };
  });
  let head = null, visor = null;
  if (body.head !== null) {
    head = new THREE.Mesh(new THREE.SphereGeometry(body.head_radius, 24, 16), materials[0]);
    visor = new THREE.Mesh(new THREE.SphereGeometry(body.head_radius * 0.45, 16, 8),
      new THREE.MeshLambertMaterial({ color: 0x2a3140 }));
    visor.scale.set(1.6, 0.7, 0.6);
    head.castShadow = visor.castShadow = true;
    group.add(head, visor);
  }
  stage.scene.add(group);
  return { body, bones, head, visor, group };
}

const Y_AXIS = V3(0, 1, 0);
// Poses the body at joint positions `P` (world Vector3s), facing `yaw`.
function poseBody(b, P, yaw) {
  b.yaw = yaw;
  const facing = V3(Math.sin(yaw), 0, Math.cos(yaw));
  const across = acrossOf(b.body, P, facing);
  const basis = new THREE.Matrix4();
  for (const bone of b.bones) {
    const from = P[bone.parent], to = P[bone.child];
    const along = to.clone().sub(from);
    const len = along.length();
    if (len < 1e-6) { bone.mesh.visible = false; continue; }
    bone.mesh.visible = true;
    along.divideScalar(len);
    bone.mesh.position.copy(from).add(to).multiplyScalar(0.5);
    // The capsule's x axis across the body, so the trunk's width lies side to side.
    const x = across.clone().addScaledVector(along, -across.dot(along));
    if (x.lengthSq() < 1e-6) bone.mesh.quaternion.setFromUnitVectors(Y_AXIS, along);
    else {
      x.normalize();
      basis.makeBasis(x, along, x.clone().cross(along));
      bone.mesh.quaternion.setFromRotationMatrix(basis);
    }
    bone.mesh.scale.set(bone.width / bone.radius, len / bone.length, 1);
  }
  if (b.head) placeHead(b, P, across);
  return b;
}
// Without a shadow map, a soft dark patch under the character keeps it on the ground.
function groundPatch(stage, at) {
  if (stage.renderer.shadowMap.enabled) return;
  for (const [r, a] of [[0.45, 0.12], [0.32, 0.14], [0.2, 0.16]]) stage.overlay.disc(V3(at.x, 0.003, at.z), r, [0, 0, 0, a]);
}
// The side-to-side axis: the line of the legs' roots, else square to the facing.
function acrossOf(body, P, facing) {
  if (body.legs) {
    const a = P[body.legs[0]].clone().sub(P[body.legs[1]]).setY(0);
    if (a.lengthSq() > 1e-6) return a.normalize();
  }
  return V3(facing.z, 0, -facing.x);
}
// The head sits over its joint along the neck; the visor faces forward.
function placeHead(b, P, across) {
  const j = b.body.head, r = b.body.head_radius;
  const parent = b.bones.find(bone => bone.child === j);
  const up = parent ? P[j].clone().sub(P[parent.parent]).normalize() : Y_AXIS.clone();
  b.head.position.copy(P[j]).addScaledVector(up, 0.8 * r);
  // Forward is square to the legs' line; of its two senses, the one the root faces.
  let forward = across.clone().cross(Y_AXIS).normalize();
  if (forward.dot(V3(Math.sin(b.yaw), 0, Math.cos(b.yaw))) < 0) forward.negate();
  b.visor.position.copy(b.head.position).addScaledVector(forward, 0.75 * r).addScaledVector(up, 0.1 * r);
  b.visor.lookAt(b.visor.position.clone().add(forward));
}

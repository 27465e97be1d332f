// The 3-D drawing shared by the viewer `mmrl play` writes and the page `mmrl serve` serves
// (spliced into each page's script): vectors, the orbit camera, projection onto the canvas,
// and the ground, boxes and skeleton. It draws with the page's `ctx` and `cam`.

// ---- vectors (world: metres, Y up) ----
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const mul = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = a => mul(a, 1 / Math.hypot(a[0], a[1], a[2]));
const ground = (p, y) => [p[0], y, p[1]]; // a recorded (x, z) ground point at height y

// ---- camera and projection ----
let W = 1, H = 1, focal = 1, eye, fwd, right, up;
const NEAR = 0.05;
function setupCamera() {
  const cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch);
  const toEye = [cp * Math.sin(cam.yaw), sp, cp * Math.cos(cam.yaw)];
  eye = add(cam.target, mul(toEye, cam.dist));
  fwd = mul(toEye, -1);
  right = norm(cross(fwd, [0, 1, 0]));
  up = cross(right, fwd);
  focal = 0.5 * H / Math.tan(0.5 * 50 * Math.PI / 180);
}
function view(p) {
  const d = sub(p, eye);
  return [dot(d, right), dot(d, up), dot(d, fwd)];
}
const screen = v => [W / 2 + focal * v[0] / v[2], H / 2 - focal * v[1] / v[2]];
function clipNear(p, q) {
  const s = (NEAR - p[2]) / (q[2] - p[2]);
  return [p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1]), NEAR];
}
// Adds the segment a-b (world) to the current path, clipped at the near plane.
function segment(a, b) {
  let va = view(a), vb = view(b);
  if (va[2] < NEAR && vb[2] < NEAR) return;
  if (va[2] < NEAR) va = clipNear(va, vb);
  else if (vb[2] < NEAR) vb = clipNear(vb, va);
  const sa = screen(va), sb = screen(vb);
  ctx.moveTo(sa[0], sa[1]);
  ctx.lineTo(sb[0], sb[1]);
}
function stroke(color, width, build) {
  ctx.beginPath();
  build();
  ctx.strokeStyle = color;
  ctx.lineWidth = width;
  ctx.stroke();
}
// Fills a polygon (world points); skipped when any point is behind the camera.
function polygon(points, fill, edge) {
  const s = [];
  for (const p of points) {
    const v = view(p);
    if (v[2] < NEAR) return;
    s.push(screen(v));
  }
  ctx.beginPath();
  ctx.moveTo(s[0][0], s[0][1]);
  for (let i = 1; i < s.length; i++) ctx.lineTo(s[i][0], s[i][1]);
  ctx.closePath();
  if (fill) { ctx.fillStyle = fill; ctx.fill(); }
  if (edge) { ctx.strokeStyle = edge; ctx.lineWidth = 1; ctx.stroke(); }
}
function circlePoints(c, r, y, n = 32) {
  const pts = [];
  for (let i = 0; i < n; i++) {
    const a = 2 * Math.PI * i / n;
    pts.push([c[0] + r * Math.cos(a), y, c[2] + r * Math.sin(a)]);
  }
  return pts;
}
function ring(c, r, y, color, width) {
  const pts = circlePoints(c, r, y);
  stroke(color, width, () => { for (let i = 0; i < pts.length; i++) segment(pts[i], pts[(i + 1) % pts.length]); });
}
function dotAt(p, radiusPx, color) {
  const v = view(p);
  if (v[2] < NEAR) return;
  const s = screen(v);
  ctx.beginPath();
  ctx.arc(s[0], s[1], radiusPx, 0, 2 * Math.PI);
  ctx.fillStyle = color;
  ctx.fill();
}
function label(p, text, color) {
  const v = view(p);
  if (v[2] < NEAR) return;
  const s = screen(v);
  ctx.fillStyle = color;
  ctx.font = "bold 13px system-ui, sans-serif";
  ctx.textAlign = "center";
  ctx.fillText(text, s[0], s[1]);
}

// ---- scene parts ----
function drawGrid() {
  const c = [Math.round(cam.target[0]), 0, Math.round(cam.target[2])];
  const reach = Math.min(60, Math.max(12, Math.ceil(cam.dist * 2.5)));
  for (const major of [false, true]) {
    stroke(major ? "#3f4754" : "#2b313a", 1, () => {
      for (let k = -reach; k <= reach; k++) {
        if (((c[0] + k) % 5 === 0) !== major) continue;
        segment([c[0] + k, 0, c[2] - reach], [c[0] + k, 0, c[2] + reach]);
      }
      for (let k = -reach; k <= reach; k++) {
        if (((c[2] + k) % 5 === 0) !== major) continue;
        segment([c[0] - reach, 0, c[2] + k], [c[0] + reach, 0, c[2] + k]);
      }
    });
  }
  // The world axes at the origin: +x red, +z blue.
  stroke("#b85450", 2, () => segment([0, 0.002, 0], [1, 0.002, 0]));
  stroke("#5078b8", 2, () => segment([0, 0.002, 0], [0, 0.002, 1]));
}

// The square the boxes live in: `area` is the recording's (or stream's) `obstacles`.
function drawArea(area) {
  if (!area) return;
  const h = area.area_size / 2, c = area.area_center;
  const corners = [[c[0] - h, 0, c[1] - h], [c[0] + h, 0, c[1] - h], [c[0] + h, 0, c[1] + h], [c[0] - h, 0, c[1] + h]];
  stroke("#6b5a3a", 2, () => { for (let i = 0; i < 4; i++) segment(corners[i], corners[(i + 1) % 4]); });
}

// A path to follow (`points`: ground [x, z]) drawn on the ground: grey up to point `walked`
// (exclusive), `color` from there on.
function drawWay(points, walked, color) {
  const p = i => ground(points[i], 0.012);
  stroke("rgba(150,160,175,0.5)", 2, () => { for (let i = 0; i + 1 < Math.min(walked + 1, points.length); i++) segment(p(i), p(i + 1)); });
  stroke(color, 3, () => { for (let i = Math.max(0, walked); i + 1 < points.length; i++) segment(p(i), p(i + 1)); });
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

const BOX_HEIGHT = 0.8;
const light = norm([0.4, 1, 0.25]);
// The faces of box `i` of `area` at `center` that face the camera, with their shading.
function boxFaces(area, center, i) {
  const ax = area.axes[i], he = area.half_extents[i];
  const along = [ax[0] * he[0], ax[1] * he[0]], across = [-ax[1] * he[1], ax[0] * he[1]];
  const corner = (sa, sb) => [center[0] + sa * along[0] + sb * across[0], center[1] + sa * along[1] + sb * across[1]];
  const g = [corner(1, 1), corner(-1, 1), corner(-1, -1), corner(1, -1)];
  const faces = [];
  for (let k = 0; k < 4; k++) {
    const a = g[k], b = g[(k + 1) % 4];
    const mid = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2];
    const n = norm([mid[0] - center[0], 0, mid[1] - center[1]]);
    if (dot(sub(eye, ground(mid, BOX_HEIGHT / 2)), n) <= 0) continue;
    const shade = 0.45 + 0.4 * Math.max(0, dot(n, light));
    faces.push([[ground(a, 0), ground(b, 0), ground(b, BOX_HEIGHT), ground(a, BOX_HEIGHT)], shade]);
  }
  if (eye[1] > BOX_HEIGHT) faces.push([g.map(p => ground(p, BOX_HEIGHT)), 0.95]);
  return faces;
}
function drawBox(area, center, i) {
  for (const [pts, shade] of boxFaces(area, center, i)) {
    const r = Math.round(150 * shade), gr = Math.round(110 * shade), b = Math.round(80 * shade);
    polygon(pts, `rgba(${r},${gr},${b},0.92)`, "rgba(30,24,18,0.8)");
  }
}

// ---- the skeleton ----
const side = name => /left|_l$|^l_|\.l$/i.test(name) ? 1 : /right|_r$|^r_|\.r$/i.test(name) ? 2 : 0;
const boneColor = ["#e8ecf2", "#5fa8ff", "#ffa64d"];
// The bones to draw of a skeleton (`joints`, `parents`, `hips`): joints above the hips sit at
// the ground root, so no bones to or from them.
function skeletonOf(joints, parents, hips) {
  const J = joints.length, aboveHips = new Array(J).fill(false);
  for (let p = parents[hips]; p !== null; p = parents[p]) aboveHips[p] = true;
  const bones = [];
  for (let j = 0; j < J; j++) {
    const p = parents[j];
    if (p !== null && !aboveHips[p] && !aboveHips[j]) bones.push([p, j]);
  }
  const head = joints.findIndex(n => /head/i.test(n) && !/end/i.test(n));
  return { joints, bones, aboveHips, head };
}
// The character at joint positions `P`, root `r` (world) facing `yaw`; with `radius`, its
// collision circle.
function drawSkeleton(sk, P, r, yaw, radius) {
  // Shadow on the ground first.
  stroke("rgba(0,0,0,0.35)", 3, () => { for (const [p, j] of sk.bones) segment([P[p][0], 0.003, P[p][2]], [P[j][0], 0.003, P[j][2]]); });
  const facing = [Math.sin(yaw), 0, Math.cos(yaw)];
  if (radius) ring(r, radius, 0.01, "rgba(120,200,255,0.7)", 1.5);
  stroke("#7fd0ff", 2, () => segment(add(r, [0, 0.01, 0]), add(r, add([0, 0.01, 0], mul(facing, 0.6)))));
  for (let s = 0; s < 3; s++) {
    stroke(boneColor[s], 3.5, () => { for (const [p, j] of sk.bones) if (side(sk.joints[j]) === s) segment(P[p], P[j]); });
  }
  for (let j = 0; j < P.length; j++) if (!sk.aboveHips[j]) dotAt(P[j], 2.5, "#ffffff");
  if (sk.head >= 0) {
    const v = view(P[sk.head]);
    if (v[2] > NEAR) {
      const s = screen(v);
      ctx.beginPath();
      ctx.arc(s[0], s[1] - focal * 0.06 / v[2], focal * 0.1 / v[2], 0, 2 * Math.PI);
      ctx.strokeStyle = boneColor[0];
      ctx.lineWidth = 2.5;
      ctx.stroke();
    }
  }
}

// Checks a .glb that `mmrl play` wrote: Khronos' glTF-Validator reports on it, and three.js
// loads it (GLTFLoader), plays its animation and puts every joint where the recording, the
// .json written beside it, has it; prints one JSON line.
//   node check_glb.mjs RUN.glb RUN.json
import { readFileSync } from "node:fs";
import validator from "gltf-validator";
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";

const [glbPath, jsonPath] = process.argv.slice(2);
const bytes = new Uint8Array(readFileSync(glbPath));
const report = await validator.validateBytes(bytes, { maxIssues: 50 });
const issues = report.issues;
const messages = issues.messages.filter(m => m.severity <= 1).map(m => `${m.code} ${m.pointer || ""}: ${m.message}`);

const gltf = await new Promise((resolve, reject) =>
  new GLTFLoader().parse(bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength), "", resolve, reject));
const rec = JSON.parse(readFileSync(jsonPath, "utf8"));
const clip = gltf.animations[0];
const mixer = new THREE.AnimationMixer(gltf.scene);
mixer.clipAction(clip).play();
let skinned = null;
gltf.scene.traverse(o => { if (o.isSkinnedMesh) skinned = o; });
const bones = rec.joints.map(name => gltf.scene.getObjectByName(THREE.PropertyBinding.sanitizeNodeName(name)));
// The joints at every tenth frame, against the recording.
let worst = 0;
const p = new THREE.Vector3();
for (let f = 0; f < rec.frames.length; f += 10) {
  mixer.setTime(f / rec.fps);
  gltf.scene.updateMatrixWorld(true);
  rec.frames[f].positions.forEach((q, j) => {
    bones[j].getWorldPosition(p);
    worst = Math.max(worst, Math.abs(p.x - q[0]), Math.abs(p.y - q[1]), Math.abs(p.z - q[2]));
  });
}
console.log(JSON.stringify({
  errors: issues.numErrors, warnings: issues.numWarnings, infos: issues.numInfos, hints: issues.numHints,
  messages, animation_s: clip.duration, tracks: clip.tracks.length, frames: rec.frames.length,
  skinned_vertices: skinned ? skinned.geometry.attributes.position.count : 0,
  bones: skinned ? skinned.skeleton.bones.length : 0, worst_joint_error_m: worst,
}));

// FunArt viewer: loads /data/scene_graph.json (the project's scene graph format) and its PLY
// meshes, draws parts coloured by motion kind, FIE frames, joint axes, and a slider per joint.
// Forward kinematics mirrors funart.scene.ArticulatedObject.T_obj_part:
//   T_obj_child(q) = T_obj_parent(q) * motion_child(q_child), joints in the object frame at rest.
import * as THREE from 'three';
import { OrbitControls } from './vendor/OrbitControls.js';
import { PLYLoader } from './vendor/PLYLoader.js';

const COLORS = { rotational: 0xe8913a, prismatic: 0x4a86e8, fixed: 0xbbbbbb, base: 0xbbbbbb, fie: 0xe0245e, collide: 0xff0000 };
const state = { ready: false, error: null, objects: [], joints: {} };
window.funartViewer = state;

const view = document.getElementById('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
renderer.setClearColor(0xf2f2f2);
view.appendChild(renderer.domElement);
const scene = new THREE.Scene();
THREE.Object3D.DEFAULT_UP.set(0, 0, 1);
const camera = new THREE.PerspectiveCamera(50, 1, 0.01, 100);
camera.up.set(0, 0, 1);
const controls = new OrbitControls(camera, renderer.domElement);
scene.add(new THREE.HemisphereLight(0xffffff, 0x666666, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(2, -3, 4);
scene.add(sun);

function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}
window.addEventListener('resize', () => { resize(); render(); });

function render() { renderer.render(scene, camera); }
controls.addEventListener('change', render);

function mat4(rows) { // row-major 4x4 from JSON -> THREE.Matrix4
  const m = new THREE.Matrix4();
  m.set(...rows.flat());
  return m;
}

function motion(joint, q) {
  const m = new THREE.Matrix4();
  if (joint.type === 'fixed' || q === 0) return m;
  const axis = new THREE.Vector3(...joint.axis).normalize();
  if (joint.type === 'prismatic') return m.makeTranslation(axis.x * q, axis.y * q, axis.z * q);
  const o = new THREE.Vector3(...joint.origin);
  const R = new THREE.Matrix4().makeRotationAxis(axis, q);
  return new THREE.Matrix4().makeTranslation(o.x, o.y, o.z).multiply(R).multiply(new THREE.Matrix4().makeTranslation(-o.x, -o.y, -o.z));
}

function T_obj_part(obj, name) {
  const part = obj.partsByName[name];
  const T = motion(part.joint, obj.q[name] || 0);
  return part.joint.parent === 'base' ? T : T_obj_part(obj, part.joint.parent).multiply(T);
}

function jointRange(part) {
  const j = part.joint;
  if (j.type === 'continuous') return [-Math.PI, Math.PI];
  if (j.lower === null || j.lower === undefined) return [0, 0];
  return [j.lower, j.upper];
}

function collides(part, q) {
  const free = part.free_range;
  return Array.isArray(free) && (q < free[0] - 1e-9 || q > free[1] + 1e-9);
}

function loadPLY(url) {
  return new Promise((resolve, reject) => new PLYLoader().load(url, resolve, undefined, reject));
}

function material(color, opacity = 1) {
  return new THREE.MeshStandardMaterial({ color, roughness: 0.8, metalness: 0.0, transparent: opacity < 1, opacity, side: THREE.DoubleSide });
}

function axisLine(joint) {
  const a = new THREE.Vector3(...joint.axis).normalize();
  const o = new THREE.Vector3(...joint.origin);
  const len = joint.type === 'prismatic' ? 0.5 : 1.0;
  const p0 = o.clone().addScaledVector(a, joint.type === 'prismatic' ? 0 : -len / 2);
  const p1 = o.clone().addScaledVector(a, joint.type === 'prismatic' ? len : len / 2);
  const geo = new THREE.BufferGeometry().setFromPoints([p0, p1]);
  const color = joint.type === 'prismatic' ? COLORS.prismatic : COLORS.rotational;
  const line = new THREE.Line(geo, new THREE.LineBasicMaterial({ color, depthTest: false }));
  line.renderOrder = 10;
  return line;
}

function fieMarker(fie) {
  const g = new THREE.Group();
  const s = new THREE.Mesh(new THREE.SphereGeometry(0.015, 12, 8), material(COLORS.fie));
  g.add(s);
  if (fie.T_obj_fie) g.applyMatrix4(mat4(fie.T_obj_fie));
  g.name = fie.name;
  return g;
}

function roomMeshes(room) {
  const g = new THREE.Group();
  const t = room.wall_thickness_m, sx = room.size_x_m, sy = room.size_y_m, h = room.height_m;
  if (room.origin_m) g.position.set(...room.origin_m);
  const box = (lo, hi, op) => {
    const m = new THREE.Mesh(new THREE.BoxGeometry(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]), material(0xdddddd, op));
    m.position.set((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
    return m;
  };
  g.add(box([-t, -t, -t], [sx + t, sy + t, 0], 1));
  g.add(box([-t, sy, 0], [sx + t, sy + t, h], 0.25));
  g.add(box([-t, 0, 0], [0, sy, h], 0.25));
  g.add(box([sx, 0, 0], [sx + t, sy, h], 0.25));
  return g; // south wall and ceiling left out so the camera can look in
}

function fmt(x, unit) { return unit === 'rad' ? `${(x * 180 / Math.PI).toFixed(1)}°` : `${x.toFixed(3)} m`; }

function updateObject(obj) {
  for (const part of obj.data.parts) {
    const node = obj.partNodes[part.name];
    if (!node) continue;
    node.matrix.copy(T_obj_part(obj, part.name));
    node.matrixWorldNeedsUpdate = true;
    const hit = collides(part, obj.q[part.name] || 0);
    node.traverse((c) => { if (c.isMesh && c.userData.kindColor !== undefined) c.material.color.setHex(hit ? COLORS.collide : c.userData.kindColor); });
    const info = document.getElementById(`info-${obj.data.name}-${part.name}`);
    if (info) {
      const q = obj.q[part.name] || 0;
      const unit = part.joint.type === 'prismatic' ? 'm' : 'rad';
      info.textContent = `q = ${fmt(q, unit)}` + (hit ? '  (collides: outside the collision-free range)' : '');
      info.className = hit ? 'collides' : 'muted';
    }
  }
}

function setJoint(id, q) {
  const [objName, partName] = id.split('/');
  const obj = state.objects.find((o) => o.data.name === objName);
  if (!obj || !obj.partsByName[partName]) throw new Error(`no joint ${id}`);
  obj.q[partName] = q;
  const slider = document.getElementById(`slider-${objName}-${partName}`);
  if (slider) slider.value = q;
  updateObject(obj);
  render();
}
state.setJoint = setJoint;

// a joint's verdict from its MuJoCo sweep record (funart check / run write extras.sim_check)
function verdict(part) {
  const sim = (part.extras || {}).sim_check;
  if (!sim) return { name: 'not checked', flags: [] };
  const flags = sim.flags || [];
  return { name: flags.length ? 'flagged' : 'verified', flags };
}

// what the page would draw wrong is an error, never "ready"
function checkJoint(where, joint) {
  const a = joint.axis || [];
  const n = Math.hypot(...a);
  if (a.length !== 3 || !a.every(Number.isFinite) || Math.abs(n - 1) > 1e-3) throw new Error(`${where}: joint axis [${a}] is not a unit vector`);
  if (joint.lower != null && !(joint.lower <= joint.upper)) throw new Error(`${where}: joint range ${joint.lower}..${joint.upper} is empty`);
}

function panel(obj) {
  const d = obj.data;
  const div = document.createElement('div');
  div.className = 'object';
  div.id = `object-${d.name}`;
  const score = d.scores && d.scores.predictor != null ? ` · score ${d.scores.predictor.toFixed(2)}` : '';
  div.innerHTML = `<h2>${d.name} <span class="muted">(${d.category})${score}</span></h2>`;
  for (const part of d.parts) {
    checkJoint(`${d.name}/${part.name}`, part.joint);
    const [lo, hi] = jointRange(part);
    const j = document.createElement('div');
    j.className = 'joint';
    const s = part.scores || {};
    const scores = [s.predictor != null ? `pred ${s.predictor.toFixed(2)}` : null, s.simulation != null ? `sim ${s.simulation.toFixed(2)}` : null, s.fused != null ? `fused ${s.fused.toFixed(2)}` : null].filter(Boolean).join(' · ');
    const unit = part.joint.type === 'prismatic' ? 'm' : 'rad';
    const free = Array.isArray(part.free_range) ? ` · free ${fmt(part.free_range[0], unit)}..${fmt(part.free_range[1], unit)}` : '';
    const fies = (part.fies || []).map((f) => f.label).join(', ');
    const v = verdict(part);
    const flags = v.flags.length ? ` (${v.flags.join(', ')})` : '';
    j.innerHTML = `<label><b class="kind-${part.kind}">${part.name}</b> ${part.label} · ${part.joint.type} ${fmt(lo, unit)}..${fmt(hi, unit)}${free}${scores ? ' · ' + scores : ''}${fies ? ' · FIEs: ' + fies : ''}</label>`
      + `<div id="verdict-${d.name}-${part.name}" class="verdict-${v.name.replace(' ', '_')}">${v.name}${flags}</div>`;
    if (part.joint.type !== 'fixed' && hi > lo) {
      const input = document.createElement('input');
      input.type = 'range'; input.min = lo; input.max = hi; input.step = (hi - lo) / 200; input.value = 0;
      input.id = `slider-${d.name}-${part.name}`;
      input.dataset.joint = `${d.name}/${part.name}`;
      input.addEventListener('input', () => setJoint(input.dataset.joint, parseFloat(input.value)));
      j.appendChild(input);
      state.joints[`${d.name}/${part.name}`] = { lower: lo, upper: hi, type: part.joint.type };
    }
    const info = document.createElement('div');
    info.id = `info-${d.name}-${part.name}`;
    info.className = 'muted';
    j.appendChild(info);
    div.appendChild(j);
  }
  return div;
}

async function buildObject(d) {
  const group = new THREE.Group();
  group.matrixAutoUpdate = false;
  group.matrix.copy(mat4(d.T_world_obj));
  const obj = { data: d, group, q: {}, partNodes: {}, partsByName: {} };
  if (d.base_mesh) {
    const geo = await loadPLY(`/data/${d.base_mesh}`);
    geo.computeVertexNormals();
    group.add(new THREE.Mesh(geo, material(COLORS.base)));
  }
  for (const fie of d.base_fies || []) group.add(fieMarker(fie));
  for (const part of d.parts) {
    obj.partsByName[part.name] = part;
    const node = new THREE.Group();
    node.matrixAutoUpdate = false;
    node.name = part.name;
    if (part.mesh) {
      const geo = await loadPLY(`/data/${part.mesh}`);
      geo.computeVertexNormals();
      const m = new THREE.Mesh(geo, material(COLORS[part.kind]));
      m.userData.kindColor = COLORS[part.kind];
      node.add(m);
    }
    for (const fie of part.fies || []) node.add(fieMarker(fie));
    group.add(node);
    group.add(axisLine(part.joint)); // the axis stays where it is at rest (object frame)
    obj.partNodes[part.name] = node;
  }
  scene.add(group);
  return obj;
}

async function main() {
  resize();
  const res = await fetch('/data/scene_graph.json');
  if (!res.ok) throw new Error(`scene_graph.json: HTTP ${res.status}`);
  const graph = await res.json();
  if (graph.room) scene.add(roomMeshes(graph.room));
  try {
    const rec = await fetch('/data/reconstruction.ply', { method: 'HEAD' });
    if (rec.ok) {
      const geo = await loadPLY('/data/reconstruction.ply');
      geo.computeVertexNormals();
      scene.add(new THREE.Mesh(geo, material(0x999999, 0.35)));
    }
  } catch (e) { /* no reconstruction: fine */ }
  const list = document.getElementById('objects');
  for (const d of graph.objects) {
    const obj = await buildObject(d);
    state.objects.push(obj);
    list.appendChild(panel(obj));
    updateObject(obj);
  }
  scene.updateMatrixWorld(true);
  const box = new THREE.Box3();
  for (const o of state.objects) box.expandByObject(o.group);
  if (box.isEmpty()) box.setFromCenterAndSize(new THREE.Vector3(), new THREE.Vector3(1, 1, 1));
  const c = box.getCenter(new THREE.Vector3()), size = box.getSize(new THREE.Vector3()).length();
  controls.target.copy(c);
  camera.position.set(c.x + 0.35 * size, c.y - 1.1 * size, c.z + 0.6 * size);
  camera.lookAt(c);
  controls.update();
  const nParts = state.objects.reduce((n, o) => n + o.data.parts.length, 0);
  const verdicts = state.objects.flatMap((o) => o.data.parts.filter((p) => p.joint.type !== 'fixed').map((p) => verdict(p).name));
  const count = (name) => verdicts.filter((v) => v === name).length;
  document.getElementById('summary').textContent = `${graph.name}: ${state.objects.length} objects, ${nParts} parts; joints: `
    + `${count('verified')} verified, ${count('flagged')} flagged, ${count('not checked')} not checked`;
  render();
  state.ready = true;
  document.getElementById('status').textContent = 'ready';
}

main().catch((e) => { state.error = String(e); document.getElementById('status').textContent = `error: ${e}`; console.error(e); });

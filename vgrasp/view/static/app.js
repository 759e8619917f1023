// The vgrasp view page: the physics hand, the tracked hand (ghost), contacts with normals, the engine's
// FSM state, rule verdicts and events; orbit camera, pause / step, WebXR "Enter VR" (three.js VRButton).
// Data: a live WebSocket (the server) or window.VGRASP_EMBED (an export, played back with a timeline).
// Message layout: vgrasp/view/feed.py (docs/view.md).
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { VRButton } from 'three/addons/webxr/VRButton.js';

const HEADER = 8, GHOST_POINTS = 21, MAX_CONTACTS = 64, NORMAL_LEN = 0.02;
const $ = (id) => document.getElementById(id);
const stats = { messages: 0, frames: 0, textMessages: 0, sceneLoaded: false, header: null, started: performance.now() };
window.vgrasp = stats;

// -- three.js scene ------------------------------------------------------------------------------
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setSize(window.innerWidth, window.innerHeight);
renderer.xr.enabled = true;
$('view').appendChild(renderer.domElement);
document.body.appendChild(VRButton.createButton(renderer));

const scene = new THREE.Scene();
scene.background = new THREE.Color(0x20242c);
scene.add(new THREE.HemisphereLight(0xffffff, 0x606070, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.4);
sun.position.set(0.5, 2, 1);
scene.add(sun);
// the simulation's world is z up, metres, the Leap device at the origin; three.js (and WebXR) is y up:
// the root turns z up into y up and stands the device 0.9 m above the floor, 0.35 m in front of the viewer
const root = new THREE.Group();
root.rotation.x = -Math.PI / 2;
root.position.set(0, 0.9, -0.35);
scene.add(root);

const camera = new THREE.PerspectiveCamera(50, window.innerWidth / window.innerHeight, 0.01, 20);
camera.position.set(0.0, 1.25, 0.15);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0.03, 1.02, -0.37);
controls.update();
// the canvas is drawn only when something in it changed (a frame, the scene, the camera, the window) or in
// VR (the headset moves): a paused, finished or lingering session costs the browser nothing per display frame
let dirty = true;
controls.addEventListener('change', () => { dirty = true; });

window.addEventListener('resize', () => {
  dirty = true;
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
});

let nodes = [], nodeDocs = [];
const world = new THREE.Group();
root.add(world);

function b64(s, Type) {
  const bin = atob(s), bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return new Type(bytes.buffer);
}

function geometry(sh) {
  const d = sh.dims;
  switch (sh.geom) {
    case 'box': return new THREE.BoxGeometry(d[0], d[1], d[2]);
    case 'sphere': return new THREE.SphereGeometry(d[0], 32, 16);
    case 'capsule': return new THREE.CapsuleGeometry(d[1], d[0], 6, 12).rotateX(Math.PI / 2);
    case 'cylinder': return new THREE.CylinderGeometry(d[1], d[1], d[0], 24).rotateX(Math.PI / 2);
    case 'plane': return new THREE.PlaneGeometry(3, 3);
    case 'mesh': {
      const g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.BufferAttribute(b64(sh.mesh.v, Float32Array), 3));
      g.setIndex(new THREE.BufferAttribute(b64(sh.mesh.f, Uint32Array), 1));
      g.computeVertexNormals();
      return g;
    }
    default: return null;
  }
}

let maxEvents = Infinity;  // lines the event log keeps (the scene message's max_events: the feed's VIEW_EVENTS)

function loadScene(msg) {
  dirty = true;
  world.clear();
  if (msg.max_events) maxEvents = msg.max_events;
  nodeDocs = msg.nodes;
  nodes = msg.nodes.map((n) => { const g = new THREE.Group(); g.userData = n; world.add(g); return g; });
  for (const sh of msg.shapes) {
    const geo = geometry(sh);
    if (!geo) continue;
    const c = new THREE.Color().setRGB(sh.rgba[0], sh.rgba[1], sh.rgba[2], THREE.SRGBColorSpace);
    const role = nodeDocs[sh.node].role;
    const mat = role === 'ground' ? new THREE.MeshLambertMaterial({ color: 0x50545c })
      : new THREE.MeshLambertMaterial({ color: c, side: THREE.DoubleSide });
    const m = new THREE.Mesh(geo, mat);
    const l = sh.local;
    m.position.set(l[0], l[1], l[2]);
    m.quaternion.set(l[3], l[4], l[5], l[6]);
    nodes[sh.node].add(m);
  }
  stats.sceneLoaded = true;
}

// tracked hands: bones as lines, joints as points (semi-transparent cyan)
const ghostSegs = 2 * (5 + 5 * 3);
const ghostPos = new Float32Array(ghostSegs * 2 * 3);
const ghostGeo = new THREE.BufferGeometry();
ghostGeo.setAttribute('position', new THREE.BufferAttribute(ghostPos, 3));
const ghost = new THREE.LineSegments(ghostGeo, new THREE.LineBasicMaterial({ color: 0x40e0ff, transparent: true, opacity: 0.75 }));
ghost.frustumCulled = false;
root.add(ghost);
// contacts: yellow dots, green normals
const dot = new THREE.InstancedMesh(new THREE.SphereGeometry(0.0025, 8, 6), new THREE.MeshBasicMaterial({ color: 0xffe040 }), MAX_CONTACTS);
dot.count = 0; dot.frustumCulled = false;
root.add(dot);
const normPos = new Float32Array(MAX_CONTACTS * 2 * 3);
const normGeo = new THREE.BufferGeometry();
normGeo.setAttribute('position', new THREE.BufferAttribute(normPos, 3));
const normals = new THREE.LineSegments(normGeo, new THREE.LineBasicMaterial({ color: 0x40ff60 }));
normals.frustumCulled = false;
root.add(normals);

const m4 = new THREE.Matrix4();
function applyFrame(buf) {
  const f = new Float32Array(buf);
  const nNodes = f[3], nGhost = f[4], nContacts = f[5];
  stats.header = Array.from(f.subarray(0, HEADER));
  let o = HEADER;
  for (let i = 0; i < nNodes; i++, o += 7) {
    const g = nodes[i];
    if (!g) continue;
    g.position.set(f[o], f[o + 1], f[o + 2]);
    g.quaternion.set(f[o + 3], f[o + 4], f[o + 5], f[o + 6]);
  }
  const gp = f.subarray(o, o + nGhost * 3);
  o += nGhost * 3;
  let k = 0;
  const seg = (a, b) => {
    for (const p of [a, b]) { ghostPos[k++] = gp[p * 3]; ghostPos[k++] = gp[p * 3 + 1]; ghostPos[k++] = gp[p * 3 + 2]; }
  };
  for (let s = 0; s < nGhost / GHOST_POINTS; s++) {
    const b = s * GHOST_POINTS;
    for (let fi = 0; fi < 5; fi++) {
      const j = b + 1 + fi * 4;
      seg(b, j); seg(j, j + 1); seg(j + 1, j + 2); seg(j + 2, j + 3);
    }
  }
  ghostGeo.attributes.position.needsUpdate = true;
  dot.count = nContacts;
  for (let i = 0; i < nContacts; i++, o += 6) {
    m4.makeTranslation(f[o], f[o + 1], f[o + 2]);
    dot.setMatrixAt(i, m4);
    normPos.set([f[o], f[o + 1], f[o + 2], f[o] + NORMAL_LEN * f[o + 3], f[o + 1] + NORMAL_LEN * f[o + 4], f[o + 2] + NORMAL_LEN * f[o + 5]], i * 6);
  }
  dot.instanceMatrix.needsUpdate = true;
  normGeo.setDrawRange(0, nContacts * 2);
  normGeo.attributes.position.needsUpdate = true;
  $('clock').textContent = `t = ${f[1].toFixed(2)} s, frame ${f[2]}` + (f[6] ? ' (paused)' : '');
  stats.frames++;
}

function esc(s) { return String(s).replace(/[&<>]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;' }[c])); }

function showState(msg) {
  const sides = Object.entries(msg.sides || {});
  $('sides').innerHTML = sides.map(([side, s]) =>
    `<div class="side"><b>${esc(side)}</b>: ${esc(s.state)}${s.held ? `, holding <b>${esc(s.held)}</b>` : ''}` +
    (s.grasped === null ? '' : ` — rules <span class="${s.grasped ? 'pass' : 'fail'}">${s.grasped ? 'pass' : 'fail'}</span>`) + '</div>').join('');
  const reasons = sides.flatMap(([, s]) => s.reasons || []);
  $('reasons').innerHTML = reasons.map((r) => `<li class="${/failed|not judged|not stable/.test(r) ? 'fail' : 'pass'}">${esc(r)}</li>`).join('');
}

function addEvents(list) {
  const log = $('log');
  for (const e of list) {
    const line = document.createElement('div');
    line.className = 'event ' + e.event;
    line.textContent = `${(e.t_view ?? 0).toFixed(2)} s ${e.side} ${e.event}${e.object_name ? ' ' + e.object_name : ''} — ${e.reason || ''}`;
    log.appendChild(line);
  }
  while (log.childElementCount > maxEvents) log.firstElementChild.remove();
  log.scrollTop = log.scrollHeight;
}

function onText(text) {
  stats.textMessages++;
  const msg = JSON.parse(text);
  if (msg.type === 'scene') loadScene(msg);
  else if (msg.type === 'state') showState(msg);
  else if (msg.type === 'events') addEvents(msg.events);
}

// -- sources ------------------------------------------------------------------------------------
let pending = null;  // latest frame not drawn yet (latest wins)
let paused = false;
let send = () => {};

const embed = window.VGRASP_EMBED;
if (embed) {
  // an export: every frame kept, played back on its own clock
  const all = b64(embed.frames, Uint8Array);
  const frames = embed.offsets.slice(0, -1).map((a, i) => all.slice(a, embed.offsets[i + 1]).buffer);
  const times = frames.map((b) => new Float32Array(b, 0, HEADER)[1]);
  loadScene(embed.scene);
  if (embed.target) {  // look at this world point from 30 cm in front of it and 15 cm above
    root.updateMatrixWorld();
    const v = root.localToWorld(new THREE.Vector3(...embed.target));
    controls.target.copy(v);
    camera.position.copy(v).add(new THREE.Vector3(0, 0.15, 0.3));
    controls.update();
  }
  $('status').textContent = `export: ${frames.length} frames`;
  const tl = $('timeline');
  $('timebox').hidden = false;
  tl.max = String(frames.length - 1);
  let i = 0, t0 = performance.now() / 1000 - times[0];
  const show = (j) => {
    i = j;
    pending = frames[j];
    tl.value = String(j);
    let st = null;
    for (const [k, s] of embed.states) { if (k <= j) st = s; else break; }
    if (st) showState(st);
    $('log').innerHTML = '';
    addEvents(embed.events.filter(([k]) => k <= j).map(([, e]) => e));
  };
  show(0);
  tl.addEventListener('input', () => { show(Number(tl.value)); t0 = performance.now() / 1000 - times[i]; });
  stats.tick = () => {
    if (paused || i >= frames.length - 1) return;
    const t = performance.now() / 1000 - t0;
    let j = i;
    while (j < frames.length - 1 && times[j + 1] <= t) j++;
    if (j !== i) show(j);
  };
  send = (cmd) => {
    if (cmd === 'step' && i < frames.length - 1) show(i + 1);
    if (cmd === 'resume') t0 = performance.now() / 1000 - times[i];
  };
} else {
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  const ws = new WebSocket(`${proto}//${location.host}/ws${location.search}`);
  ws.binaryType = 'arraybuffer';
  ws.onopen = () => { $('status').textContent = 'live'; };
  ws.onclose = () => { $('status').textContent = 'disconnected'; };
  ws.onmessage = (ev) => {
    stats.messages++;
    if (typeof ev.data === 'string') onText(ev.data);
    else { pending = ev.data; stats.header = Array.from(new Float32Array(ev.data, 0, HEADER)); }
  };
  send = (cmd) => { if (ws.readyState === 1) ws.send(JSON.stringify({ cmd })); };
}

$('pause').addEventListener('click', () => {
  paused = !paused;
  $('pause').textContent = paused ? 'resume' : 'pause';
  send(paused ? 'pause' : 'resume');
});
$('step').addEventListener('click', () => {
  paused = true;
  $('pause').textContent = 'resume';
  send('step');
});

// screen position (CSS pixels) of a node's origin, for tests and tools
const v3 = new THREE.Vector3();
stats.project = (role, name) => {
  const g = nodes.find((n) => n.userData.role === role && (name === undefined || n.userData.name === name));
  if (!g) return null;
  g.getWorldPosition(v3).project(camera);
  return [(v3.x + 1) / 2 * window.innerWidth, (1 - v3.y) / 2 * window.innerHeight];
};
stats.nodes = () => nodeDocs;
stats.xrPresenting = () => renderer.xr.isPresenting;
renderer.xr.addEventListener('sessionstart', () => { stats.xrFramesAtStart = stats.rendered || 0; });

renderer.setAnimationLoop(() => {
  if (stats.tick) stats.tick();
  if (pending) { applyFrame(pending); pending = null; dirty = true; }
  controls.update();
  if (!dirty && !renderer.xr.isPresenting) return;
  dirty = false;
  renderer.render(scene, camera);
  stats.rendered = (stats.rendered || 0) + 1;
});

// The viewer's page: draws the state frames the server sends and sends the person's commands.
// The server owns the simulation; nothing here decides what the arm or the obstacle does.
import * as THREE from 'three';
import { OrbitControls } from '/vendor/three/OrbitControls.js';

const $ = (id) => document.getElementById(id);
const view = $('scene');

// --- the scene (z up, metres, as the simulator) -------------------------------------------
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
view.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf4f5f7);
const camera = new THREE.PerspectiveCamera(40, 1, 0.05, 50);
camera.up.set(0, 0, 1);
camera.position.set(3.3, -3.0, 2.2);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0.55, 0, 0.7);
controls.update();

scene.add(new THREE.HemisphereLight(0xffffff, 0x8899aa, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(2, -3, 5);
scene.add(sun);
const grid = new THREE.GridHelper(4, 40, 0x99a0aa, 0xd0d4da);
grid.rotation.x = Math.PI / 2;
scene.add(grid);
scene.add(new THREE.AxesHelper(0.3));

const armMaterial = new THREE.MeshStandardMaterial({ color: 0xe08a2c, roughness: 0.55 });
const columnMaterial = new THREE.MeshStandardMaterial({ color: 0x8a8f98, roughness: 0.6 });
const hitMaterial = new THREE.MeshStandardMaterial({ color: 0xd0342c, roughness: 0.5 });
const capsules = [];

// The target and the reach sphere are drawn over the arm: the tool covers them once reached.
const target = new THREE.Mesh(new THREE.SphereGeometry(0.02, 20, 12),
  new THREE.MeshBasicMaterial({ color: 0x1e9e4a, depthTest: false, transparent: true }));
target.renderOrder = 2;
scene.add(target);
const reach = new THREE.Mesh(new THREE.SphereGeometry(1, 24, 12),
  new THREE.MeshBasicMaterial({ color: 0x1e9e4a, wireframe: true, transparent: true, opacity: 0.35, depthTest: false }));
reach.renderOrder = 2;
scene.add(reach);
// Plumb lines to the floor: where things are in depth.
function plumb(color) {
  const g = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), new THREE.Vector3()]);
  const l = new THREE.Line(g, new THREE.LineDashedMaterial({ color, dashSize: 0.03, gapSize: 0.02 }));
  scene.add(l);
  return (p) => { g.setFromPoints([p, new THREE.Vector3(p.x, p.y, 0)]); l.computeLineDistances(); };
}
const targetPlumb = plumb(0x1e9e4a);
const obstaclePlumb = plumb(0x2b6cd8);
const obstacle = new THREE.Mesh(new THREE.SphereGeometry(1, 40, 24),
  new THREE.MeshStandardMaterial({ color: 0x2b6cd8, transparent: true, opacity: 0.6, roughness: 0.3 }));
obstacle.visible = false;
scene.add(obstacle);
const lineGeometry = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), new THREE.Vector3()]);
const closest = new THREE.Line(lineGeometry, new THREE.LineBasicMaterial({ color: 0x333333 }));
closest.visible = false;
scene.add(closest);
const TRAIL = 240;
const trailGeometry = new THREE.BufferGeometry();
trailGeometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(TRAIL * 3), 3));
const trail = new THREE.Line(trailGeometry, new THREE.LineBasicMaterial({ color: 0x7a4fc9 }));
scene.add(trail);
let trailPoints = [];
let box = null;

const v3 = (a) => new THREE.Vector3(a[0], a[1], a[2]);
const Y = new THREE.Vector3(0, 1, 0);

function placeCapsule(i, c, collided) {
  const a = v3(c.a), b = v3(c.b);
  const length = a.distanceTo(b);
  let mesh = capsules[i];
  if (!mesh || Math.abs(mesh.userData.length - length) > 1e-3 || mesh.userData.r !== c.r) {
    if (mesh) { scene.remove(mesh); mesh.geometry.dispose(); }
    mesh = new THREE.Mesh(new THREE.CapsuleGeometry(c.r, length, 8, 20), i === 0 ? columnMaterial : armMaterial);
    mesh.userData = { length, r: c.r };
    capsules[i] = mesh;
    scene.add(mesh);
  }
  mesh.position.copy(a).add(b).multiplyScalar(0.5);
  const dir = b.clone().sub(a);
  if (dir.lengthSq() > 1e-12) mesh.quaternion.setFromUnitVectors(Y, dir.normalize());
  mesh.material = collided && i > 0 ? hitMaterial : (i === 0 ? columnMaterial : armMaterial);
}

// --- numbers ------------------------------------------------------------------------------
const cm = (x) => (x === null || x === undefined ? '∞' : `${(x * 100).toFixed(1)} cm`);
const num = (x) => x.toFixed(2);
let hello = null;
let last = null;

function show(s) {
  last = s;
  window.colavState = s;
  s.capsules.forEach((c, i) => placeCapsule(i, c, s.collided));
  target.position.copy(v3(s.target));
  reach.position.copy(target.position);
  targetPlumb(target.position);
  if (s.obstacle && hello.obstacle) {
    obstacle.visible = true;
    obstacle.position.copy(v3(s.obstacle.pos));
    obstacle.scale.setScalar(hello.obstacle.radius);
    obstaclePlumb(obstacle.position);
  } else {
    obstacle.visible = false;
  }
  if (s.closest) {
    closest.visible = true;
    lineGeometry.setFromPoints([v3(s.closest.arm), v3(s.closest.obstacle)]);
    const c = s.clearance;
    closest.material.color.set(c === null || c > 0.1 ? 0x1e9e4a : c > 0 ? 0xe0a800 : 0xd0342c);
  }
  if (s.step <= 1) trailPoints = [];
  trailPoints.push(s.tip);
  if (trailPoints.length > TRAIL) trailPoints.shift();
  const pos = trailGeometry.attributes.position;
  trailPoints.forEach((p, i) => pos.setXYZ(i, p[0], p[1], p[2]));
  pos.needsUpdate = true;
  trailGeometry.setDrawRange(0, trailPoints.length);

  $('pilot').textContent = s.pilot ? s.pilot.name : hello.file || 'trace';
  $('version').textContent = s.pilot ? s.pilot.version : '-';
  $('step').textContent = `${s.episode} · ${s.step} / ${hello.episode_steps}`;
  $('d_target').textContent = cm(s.d_target);
  $('clearance').textContent = cm(s.clearance);
  $('clearance').className = s.collided ? 'hit' : '';
  // Traces written before these fields have neither.
  $('sp_margin').textContent = s.sp_margin === undefined || s.sp_margin === null ? '–' : cm(s.sp_margin);
  $('sp_margin').className = s.sp_margin < 0 ? 'hit' : '';
  $('changed_by').textContent = s.changed_by === 'brake' ? 'shield brakes' : s.changed_by || 'none';
  $('changed_by').className = s.changed_by === 'brake' ? 'hit' : '';
  // Traces do not hold the floor's distance.
  $('d_floor').textContent = s.d_floor === null ? '–' : cm(s.d_floor);
  $('reward').textContent = num(s.reward.total);
  $('terms').textContent = `${num(s.reward.target)} · ${num(s.reward.action)} · ${num(s.reward.obstacle)}`;
  $('mode').textContent = s.mode ? s.mode : (hello.obstacle ? 'as traced' : 'none');
  if (s.mode && $('modes').value !== s.mode && document.activeElement !== $('modes')) $('modes').value = s.mode;
  if (s.pilot && $('pilots').value !== s.pilot.name && document.activeElement !== $('pilots')) $('pilots').value = s.pilot.name;
  $('pause').textContent = s.paused ? 'resume' : 'pause';
  $('r-pause').textContent = s.paused ? 'play' : 'pause';
  if (s.frame !== null && !sliding) $('slider').value = s.frame;
  if (box) box.visible = s.mode === 'manual';
}

// --- the connection -----------------------------------------------------------------------
// The page's query carries the viewer's token where it asks for one (served beyond loopback).
const socket = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws${location.search}`);
const send = (cmd) => { if (socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(cmd)); };
let errorTimer = null;
socket.onopen = () => { $('status').textContent = 'connected'; };
socket.onclose = () => { $('status').textContent = 'disconnected: reload once the viewer runs again'; };
socket.onmessage = (event) => {
  const m = JSON.parse(event.data);
  if (m.type === 'hello') {
    hello = m;
    $('source').textContent = m.source === 'replay' ? `replay · setting ${m.setting}` : `live · setting ${m.setting}`;
    $('live-controls').hidden = m.source !== 'live';
    $('replay-controls').hidden = m.source !== 'replay';
    $('help').textContent = m.source === 'replay'
      ? 'Drag to orbit, wheel to zoom; the slider picks the step.'
      : $('help').textContent;
    $('pilots').replaceChildren(...m.pilots.map((p) => new Option(p, p)));
    if (m.frames) $('slider').max = m.frames - 1;
    reach.scale.setScalar(m.reach_radius);
    if (m.obstacle) {
      box = new THREE.Box3Helper(new THREE.Box3(v3(m.obstacle_box[0]), v3(m.obstacle_box[1])), 0x9fb4d8);
      box.visible = false;
      scene.add(box);
    }
  } else if (m.type === 'state') {
    show(m);
  } else if (m.type === 'error') {
    $('error').textContent = m.message;
    clearTimeout(errorTimer);
    errorTimer = setTimeout(() => { $('error').textContent = ''; }, 5000);
  }
};

// --- controls -----------------------------------------------------------------------------
const after = (el) => { el.blur(); };
$('pilots').onchange = (e) => { send({ cmd: 'pilot', name: e.target.value }); after(e.target); };
$('modes').onchange = (e) => { send({ cmd: 'mode', mode: e.target.value }); after(e.target); };
$('speed').onchange = (e) => { send({ cmd: 'speed', factor: Number(e.target.value) }); after(e.target); };
const toggle = () => send({ cmd: last && last.paused ? 'resume' : 'pause' });
$('pause').onclick = toggle;
$('r-pause').onclick = toggle;
$('step-btn').onclick = () => send({ cmd: 'step' });
$('r-step').onclick = () => send({ cmd: 'step' });
$('reset').onclick = () => send({ cmd: 'reset' });
$('new-target').onclick = () => send({ cmd: 'new_target' });
$('new-episode').onclick = () => send({ cmd: 'new_episode' });
let sliding = false;
$('slider').oninput = (e) => { sliding = true; send({ cmd: 'seek', frame: Number(e.target.value) }); };
$('slider').onchange = () => { sliding = false; };

// Keys steer relative to the view: up/W is away from the camera, left/A to its left.
const held = new Set();
const KEYS = {
  ArrowUp: [1, 0, 0], KeyW: [1, 0, 0], ArrowDown: [-1, 0, 0], KeyS: [-1, 0, 0],
  ArrowLeft: [0, -1, 0], KeyA: [0, -1, 0], ArrowRight: [0, 1, 0], KeyD: [0, 1, 0],
  PageUp: [0, 0, 1], KeyE: [0, 0, 1], PageDown: [0, 0, -1], KeyQ: [0, 0, -1],
};
let sent = [0, 0, 0];
function horizontalForward() {
  const forward = new THREE.Vector3();
  camera.getWorldDirection(forward);
  forward.z = 0;
  if (forward.lengthSq() < 1e-9) forward.set(1, 0, 0);
  return forward.normalize();
}
// What "away from the camera" is now, for tests that press keys.
window.colavCamera = { get forward() { const f = horizontalForward(); return [f.x, f.y]; } };
function steering() {
  const forward = horizontalForward();
  const right = new THREE.Vector3().crossVectors(forward, new THREE.Vector3(0, 0, 1));
  const d = new THREE.Vector3();
  for (const k of held) {
    const [f, r, u] = KEYS[k];
    d.addScaledVector(forward, f).addScaledVector(right, r);
    d.z += u;
  }
  if (d.lengthSq() > 1) d.normalize();
  return [d.x, d.y, d.z].map((x) => Math.max(-1, Math.min(1, Number(x.toFixed(3)))));
}
function steer() {
  const d = steering();
  if (d.some((x, i) => Math.abs(x - sent[i]) > 1e-3)) {
    sent = d;
    send({ cmd: 'steer', dir: d });
  }
}
function takeOver() {
  if (last && last.mode && last.mode !== 'manual') send({ cmd: 'mode', mode: 'manual' });
}
window.addEventListener('keydown', (e) => {
  if (!(e.code in KEYS) || e.target.tagName === 'SELECT' || e.target.tagName === 'INPUT') return;
  e.preventDefault();
  if (!hello || hello.source !== 'live' || !hello.obstacle) return;
  if (!held.has(e.code)) { takeOver(); held.add(e.code); steer(); }
});
window.addEventListener('keyup', (e) => { if (held.delete(e.code)) steer(); });
window.addEventListener('blur', () => { held.clear(); steer(); });

// Dragging the obstacle: it heads for the pointer on a horizontal plane through its centre
// (with Shift, a vertical plane facing the camera).
const raycaster = new THREE.Raycaster();
const pointer = new THREE.Vector2();
let dragPlane = null;
function ray(e) {
  const r = renderer.domElement.getBoundingClientRect();
  pointer.set(((e.clientX - r.left) / r.width) * 2 - 1, -((e.clientY - r.top) / r.height) * 2 + 1);
  raycaster.setFromCamera(pointer, camera);
}
renderer.domElement.addEventListener('pointerdown', (e) => {
  if (!obstacle.visible || !hello || hello.source !== 'live') return;
  ray(e);
  if (raycaster.intersectObject(obstacle).length === 0) return;
  controls.enabled = false;
  takeOver();
  const normal = e.shiftKey
    ? camera.getWorldDirection(new THREE.Vector3()).setZ(0).normalize()
    : new THREE.Vector3(0, 0, 1);
  dragPlane = new THREE.Plane().setFromNormalAndCoplanarPoint(normal, obstacle.position);
});
let lastGoal = 0;
renderer.domElement.addEventListener('pointermove', (e) => {
  if (!dragPlane || performance.now() - lastGoal < 30) return;
  ray(e);
  const p = new THREE.Vector3();
  if (raycaster.ray.intersectPlane(dragPlane, p)) {
    lastGoal = performance.now();
    send({ cmd: 'goal', pos: [p.x, p.y, p.z] });
  }
});
window.addEventListener('pointerup', () => { dragPlane = null; controls.enabled = true; });

// --- drawing ------------------------------------------------------------------------------
function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
}
new ResizeObserver(resize).observe(view);
resize();
renderer.setAnimationLoop(() => {
  if (held.size) steer();
  controls.update();
  renderer.render(scene, camera);
  if (last) window.colavReady = true;
});

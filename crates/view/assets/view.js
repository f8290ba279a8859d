// The replay page of `exocal view` (docs/formats.md §7, "exocal view"): reads the data
// block that exocal embedded (#exocal-data), draws every shown source in the hand frame H
// with three.js (the vendored bundle defines the global THREE) and plays it back.
// The page computes no kinematics: every point, angle and tip comes from exocal.
'use strict';
(() => {
  const data = JSON.parse(document.getElementById('exocal-data').textContent);
  const n = data.time_s.length;
  const $ = (id) => document.getElementById(id);
  const view = { ready: false, frame: 0, playing: false, speed: 1, framesDrawn: 0, workMs: [], data };
  window.exocalView = view;

  // ---- scene -------------------------------------------------------------------------
  const canvas = $('scene');
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: false, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setClearColor(0xffffff, 1);
  view.renderer = renderer;
  const scene = new THREE.Scene();
  const camera = new THREE.PerspectiveCamera(35, 1, 1, 5000);
  // H: x distal, y dorsal, z radial. Seen from the radial side, a little from above.
  camera.up.set(0, 1, 0);
  const controls = new THREE.OrbitControls(camera, canvas);
  controls.enableDamping = false;
  controls.addEventListener('change', () => draw());

  // Every rod (a segment between two points) and every ball (a joint) of the page is an
  // instance of one of two instanced meshes: two draw calls for the whole scene, which
  // keeps software WebGL (no GPU) above 30 frames per second. Unlit, one flat colour each.
  const slots = { rods: [], balls: [] };
  const rodSlot = (color, r) => slots.rods.push({ color, r }) - 1;
  const ballSlot = (color, r) => slots.balls.push({ color, r }) - 1;
  const pt = (flat, k) => [flat[3 * k], flat[3 * k + 1], flat[3 * k + 2]];
  const PATH_STEP_MM = 0.25;
  const finite = (flat) => flat && flat.every((v) => v !== null && Number.isFinite(v));

  // One hand source (a method or the mocap): per digit 3 rods, 4 balls and the tip path.
  function handLayer(key, label, color, skeleton, radius) {
    const group = new THREE.Group();
    group.name = key;
    const digits = [];
    for (const [digit, frames] of Object.entries(skeleton)) {
      const rods = [0, 1, 2].map(() => rodSlot(color, radius));
      const balls = [0, 1, 2, 3].map(() => ballSlot(color, radius * 1.5));
      // The tip path as drawn: a point closer than PATH_STEP_MM to the last one drawn is
      // left out (about a pixel at the opening zoom): fewer segments for software WebGL to
      // rasterise each frame; the data and the readout keep every frame.
      const path = [];
      for (const f of frames) {
        if (!finite(f)) continue;
        const n = path.length;
        const near = n > 0 && Math.hypot(f[9] - path[n - 3], f[10] - path[n - 2], f[11] - path[n - 1]) < PATH_STEP_MM;
        if (!near) path.push(f[9], f[10], f[11]);
      }
      const geom = new THREE.BufferGeometry();
      geom.setAttribute('position', new THREE.BufferAttribute(new Float32Array(path), 3));
      group.add(new THREE.Line(geom, new THREE.LineBasicMaterial({ color })));
      digits.push({ frames, rods, balls });
    }
    scene.add(group);
    return {
      key, label, color, group,
      update(f, show) {
        for (const g of digits) {
          const s = g.frames[f];
          const ok = show && finite(s);
          g.rods.forEach((i, k) => (ok ? placeRod(i, pt(s, k), pt(s, k + 1)) : hideRod(i)));
          g.balls.forEach((i, k) => (ok ? placeBall(i, pt(s, k)) : hideBall(i)));
        }
      },
    };
  }

  const layers = [];
  if (data.mocap) layers.push(handLayer('mocap', data.mocap.label, data.mocap.color, data.mocap.skeleton, 2.6));
  for (const m of data.methods) layers.push(handLayer(m.key, m.label, m.color, m.skeleton, 1.8));

  // The exoskeleton's linkage at the calibrated links: exo links as rods, virtual links thin.
  if (data.linkage) {
    const L = data.linkage;
    const group = new THREE.Group();
    group.name = 'linkage';
    const digits = [];
    for (const g of Object.values(L.digits)) {
      const exo = g.exo.map(() => rodSlot(L.exo_color, 1.2));
      const virt = g.virtual_links.map(() => rodSlot(L.virtual_color, 0.5));
      const balls = g.names.map(() => ballSlot(L.exo_color, 1.6));
      digits.push({ g, exo, virt, balls });
    }
    scene.add(group);
    layers.push({
      key: 'linkage', label: L.label, color: L.exo_color, group,
      update(f, show) {
        for (const { g, exo, virt, balls } of digits) {
          const s = g.points[f];
          const ok = show && finite(s);
          g.exo.forEach(([i, j], k) => (ok ? placeRod(exo[k], pt(s, i), pt(s, j)) : hideRod(exo[k])));
          g.virtual_links.forEach(([i, j], k) => (ok ? placeRod(virt[k], pt(s, i), pt(s, j)) : hideRod(virt[k])));
          balls.forEach((i, k) => (ok ? placeBall(i, pt(s, k)) : hideBall(i)));
        }
      },
    });
  }

  const flat = new THREE.MeshBasicMaterial({ color: 0xffffff });
  const rods = new THREE.InstancedMesh(new THREE.CylinderGeometry(1, 1, 1, 12, 1), flat, Math.max(slots.rods.length, 1));
  const balls = new THREE.InstancedMesh(new THREE.SphereGeometry(1, 14, 10), flat, Math.max(slots.balls.length, 1));
  for (const [mesh, list] of [[rods, slots.rods], [balls, slots.balls]]) {
    list.forEach((x, i) => mesh.setColorAt(i, new THREE.Color(x.color)));
    mesh.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
    mesh.frustumCulled = false;
    scene.add(mesh);
  }
  const up = new THREE.Vector3(0, 1, 0);
  const a = new THREE.Vector3(), b = new THREE.Vector3(), d = new THREE.Vector3(), sc = new THREE.Vector3();
  const q = new THREE.Quaternion(), m4 = new THREE.Matrix4(), none = new THREE.Matrix4().makeScale(0, 0, 0);
  function placeRod(i, p, r) {
    a.set(p[0], p[1], p[2]);
    b.set(r[0], r[1], r[2]);
    d.subVectors(b, a);
    const len = d.length();
    if (!(len > 1e-9)) return hideRod(i);
    q.setFromUnitVectors(up, d.divideScalar(len));
    const w = slots.rods[i].r;
    rods.setMatrixAt(i, m4.compose(a.add(b).multiplyScalar(0.5), q, sc.set(w, len, w)));
  }
  const hideRod = (i) => rods.setMatrixAt(i, none);
  function placeBall(i, p) {
    const w = slots.balls[i].r;
    q.identity();
    balls.setMatrixAt(i, m4.compose(a.set(p[0], p[1], p[2]), q, sc.set(w, w, w)));
  }
  const hideBall = (i) => balls.setMatrixAt(i, none);

  // Frame the camera on everything the trial shows.
  const box = { min: [Infinity, Infinity, Infinity], max: [-Infinity, -Infinity, -Infinity] };
  const grow = (flat) => {
    if (!finite(flat)) return;
    for (let i = 0; i < flat.length; i++) {
      box.min[i % 3] = Math.min(box.min[i % 3], flat[i]);
      box.max[i % 3] = Math.max(box.max[i % 3], flat[i]);
    }
  };
  for (const src of [...data.methods, ...(data.mocap ? [data.mocap] : [])])
    for (const frames of Object.values(src.skeleton)) frames.forEach(grow);
  if (!Number.isFinite(box.min[0])) { box.min = [-50, -50, -50]; box.max = [100, 50, 50]; }
  const centre = box.min.map((v, i) => 0.5 * (v + box.max[i]));
  const size = Math.max(...box.max.map((v, i) => v - box.min[i]), 50);
  controls.target.set(...centre);
  camera.position.set(centre[0] + 0.25 * size, centre[1] + 0.9 * size, centre[2] + 2.0 * size);
  camera.near = size / 50;
  camera.far = size * 50;
  controls.update();
  const grid = new THREE.GridHelper(Math.ceil(size * 1.6 / 20) * 20, Math.ceil(size * 1.6 / 20), 0xcccccc, 0xe6e6e6);
  grid.position.set(centre[0], box.min[1] - 10, centre[2]);
  scene.add(grid);

  // ---- readout -----------------------------------------------------------------------
  const col = (m, name) => m.columns.indexOf(name);
  const fmt = (v, digits = 1) => (v === null || v === undefined || !Number.isFinite(v) ? '–' : v.toFixed(digits));
  function tipError(m, digit, f) {
    const mc = data.mocap && data.mocap.digits[digit];
    if (!mc || !mc.tip_mm[f]) return null;
    const x = m.rows[f][col(m, digit + '_tip_x_mm')], y = m.rows[f][col(m, digit + '_tip_y_mm')];
    const [mx, my] = mc.tip_mm[f];
    return mx === null ? null : Math.hypot(x - mx, y - my);
  }
  function jointError(m, digit, joint, k, f) {
    const mc = data.mocap && data.mocap.digits[digit];
    const v = m.rows[f][col(m, `${digit}_${joint}_deg`)];
    if (!mc || !mc.joints_deg[f] || mc.joints_deg[f][k] === null) return null;
    return v - mc.joints_deg[f][k];
  }
  function readout(f) {
    const shown = data.methods.filter((m) => visible[m.key]);
    let html = '<table><thead><tr><th>digit</th><th>quantity</th>';
    if (data.mocap) html += `<th>${data.mocap.label}</th>`;
    for (const m of shown) html += `<th style="color:${m.color}">${m.label}</th>`;
    html += '</tr></thead><tbody>';
    for (const dg of data.digits) {
      const mc = data.mocap && data.mocap.digits[dg.name];
      dg.joints.forEach((j, k) => {
        html += `<tr><td>${dg.name}</td><td>${j.toUpperCase()} (°)</td>`;
        if (data.mocap) html += `<td>${mc && mc.joints_deg[f] ? fmt(mc.joints_deg[f][k]) : '–'}</td>`;
        for (const m of shown) {
          const v = m.rows[f][col(m, `${dg.name}_${j}_deg`)];
          const e = jointError(m, dg.name, j, k, f);
          html += `<td>${fmt(v)}${e === null ? '' : ` <span class="err">(${e >= 0 ? '+' : ''}${fmt(e)})</span>`}</td>`;
        }
        html += '</tr>';
      });
      if (data.mocap) {
        html += `<tr><td>${dg.name}</td><td>tip error (mm)</td><td></td>`;
        for (const m of shown) html += `<td>${fmt(tipError(m, dg.name, f))}</td>`;
        html += '</tr>';
      }
    }
    html += '</tbody></table>';
    $('readout').innerHTML = html;
  }

  // ---- state and controls ------------------------------------------------------------
  const visible = {};
  for (const l of layers) visible[l.key] = true;
  const toggles = $('toggles');
  for (const l of layers) {
    const id = 'show-' + l.key;
    const lab = document.createElement('label');
    lab.innerHTML = `<input type="checkbox" id="${id}" checked> <span class="swatch" style="background:${l.color}"></span>${l.label}`;
    toggles.appendChild(lab);
    $(id).addEventListener('change', (e) => {
      visible[l.key] = e.target.checked;
      l.group.visible = e.target.checked;
      setFrame(view.frame);
    });
  }
  const slider = $('time');
  slider.max = String(n - 1);
  slider.addEventListener('input', () => { pause(); setFrame(Number(slider.value)); });
  $('play').addEventListener('click', () => (view.playing ? pause() : play()));
  $('speed').addEventListener('change', (e) => { view.speed = Number(e.target.value); });
  $('worst').addEventListener('click', () => { pause(); setFrame(worstFrame()); });

  function frameAt(t) {
    let lo = 0, hi = n - 1;
    if (!(t > data.time_s[0])) return 0;
    if (t >= data.time_s[hi]) return hi;
    while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (data.time_s[mid] <= t) lo = mid; else hi = mid; }
    return t - data.time_s[lo] <= data.time_s[hi] - t ? lo : hi;
  }
  // The frame where a shown method's fingertip is furthest from the mocap's (any digit);
  // without mocap, the frame where two shown methods' fingertips are furthest apart.
  function worstFrame() {
    const shown = data.methods.filter((m) => visible[m.key]);
    let best = { f: view.frame, e: -1 };
    for (let f = 0; f < n; f++) for (const m of shown) for (const dg of data.digits) {
      let e = data.mocap ? tipError(m, dg.name, f) : null;
      if (!data.mocap && shown.length > 1) {
        const o = shown[0];
        e = Math.hypot(m.rows[f][col(m, dg.name + '_tip_x_mm')] - o.rows[f][col(o, dg.name + '_tip_x_mm')],
          m.rows[f][col(m, dg.name + '_tip_y_mm')] - o.rows[f][col(o, dg.name + '_tip_y_mm')]);
      }
      if (e !== null && Number.isFinite(e) && e > best.e) best = { f, e };
    }
    return best.f;
  }
  view.worstFrame = worstFrame;

  function setFrame(f) {
    view.frame = Math.max(0, Math.min(n - 1, f));
    slider.value = String(view.frame);
    $('clock').textContent = `t = ${data.time_s[view.frame].toFixed(3)} s · frame ${view.frame + 1} / ${n}`;
    for (const l of layers) l.update(view.frame, visible[l.key]);
    rods.instanceMatrix.needsUpdate = true;
    balls.instanceMatrix.needsUpdate = true;
    readout(view.frame);
    draw();
  }
  view.setFrame = setFrame;
  view.frameAt = frameAt;

  let clock = null;
  function play() {
    if (view.frame >= n - 1) setFrame(0);
    view.playing = true;
    $('play').textContent = 'Pause';
    clock = null;
    requestAnimationFrame(tick);
  }
  function pause() {
    view.playing = false;
    $('play').textContent = 'Play';
  }
  view.play = play;
  view.pause = pause;
  function tick(now) {
    if (!view.playing) return;
    if (clock === null) { clock = now; view.t = data.time_s[view.frame]; }
    view.t += ((now - clock) / 1000) * view.speed;
    clock = now;
    const f = frameAt(view.t);
    const started = performance.now();
    if (f !== view.frame) setFrame(f);
    else draw();
    // The page's own work per displayed frame (a measure for the browser test).
    if (view.workMs.length < 1000) view.workMs.push(performance.now() - started);
    if (view.t >= data.time_s[n - 1]) { pause(); return; }
    requestAnimationFrame(tick);
  }

  function resize() {
    const w = canvas.clientWidth, h = canvas.clientHeight;
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(h, 1);
    camera.updateProjectionMatrix();
    draw();
  }
  function draw() {
    renderer.render(scene, camera);
    view.framesDrawn++;
  }
  // The canvas pixels where the shown sources' points of frames `fs` fall (a test aid).
  view.screenBox = (fs) => {
    const v = new THREE.Vector3();
    const r = { x0: Infinity, y0: Infinity, x1: -Infinity, y1: -Infinity };
    const w = canvas.clientWidth, h = canvas.clientHeight;
    const srcs = [...data.methods, ...(data.mocap ? [data.mocap] : [])].filter((s) => visible[s.key || 'mocap']);
    const flats = [];
    for (const s of srcs) for (const frames of Object.values(s.skeleton)) for (const f of fs) flats.push(frames[f]);
    if (data.linkage && visible.linkage) for (const g of Object.values(data.linkage.digits)) for (const f of fs) flats.push(g.points[f]);
    for (const flat of flats) {
      if (!finite(flat)) continue;
      for (let k = 0; k < flat.length / 3; k++) {
        v.set(...pt(flat, k)).project(camera);
        const x = (v.x + 1) / 2 * w, y = (1 - v.y) / 2 * h;
        r.x0 = Math.min(r.x0, x); r.x1 = Math.max(r.x1, x); r.y0 = Math.min(r.y0, y); r.y1 = Math.max(r.y1, y);
      }
    }
    return r;
  };

  // Deep links: #t=2.21 opens paused at that time, #t=2.21&play plays from it.
  function fromHash() {
    const h = new URLSearchParams(location.hash.replace(/^#/, ''));
    const t = Number(h.get('t'));
    setFrame(h.has('t') && Number.isFinite(t) ? frameAt(t) : 0);
    if (h.has('play')) play(); else pause();
  }
  window.addEventListener('hashchange', fromHash);
  window.addEventListener('resize', resize);
  resize();
  fromHash();
  view.ready = true;
})();

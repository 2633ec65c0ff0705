// The viewer page's script (pgl-view, docs/VIEW.md): draws the scene data that pgl-view wrote
// into #scene-data with three.js (the global THREE, bundled in the page). It computes nothing
// that the reports compute: routes, smoothed curves and collisions come from the data as they
// are. Coordinates are voxel units with z up; voxel p spans [p, p + 1], so a UAV at p is drawn
// at p + 0.5.
(function () {
  'use strict';

  const $ = (id) => document.getElementById(id);
  const data = JSON.parse($('scene-data').textContent);

  function fail(msg) {
    const m = $('message');
    m.textContent = msg;
    m.hidden = false;
    console.error('pgl-view: ' + msg);
  }

  let renderer;
  try {
    renderer = new THREE.WebGLRenderer({ canvas: $('view'), antialias: true, preserveDrawingBuffer: true });
  } catch (e) {
    fail('WebGL is not available in this browser (' + e.message + '): the 3D view cannot be drawn.');
    return;
  }
  renderer.setPixelRatio(window.devicePixelRatio || 1);

  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xf4f5f7);
  const camera = new THREE.PerspectiveCamera(40, 1, 0.1, 5000);
  camera.up.set(0, 0, 1);
  const controls = new THREE.OrbitControls(camera, renderer.domElement);
  controls.enableDamping = false;
  scene.add(new THREE.AmbientLight(0xffffff, 1.7));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  scene.add(sun);

  const state = {
    inst: 0, file: 0, t: 0, playing: false, last: null, dims: null,
    world: null, routes: null,
  };
  const show = () => ({
    obstacles: $('show-obstacles').checked,
    raw: $('show-raw').checked,
    smooth: $('show-smooth').checked,
    ref: $('show-ref').checked,
    collisions: $('show-collisions').checked,
  });

  // ---- geometry helpers ---------------------------------------------------------------
  const centre = (a, i) => new THREE.Vector3(a[3 * i] + 0.5, a[3 * i + 1] + 0.5, a[3 * i + 2] + 0.5);
  // Routes and curves are delta-coded: each entry adds to the one three places before it.
  const undelta = (d) => { const a = d.slice(); for (let i = 3; i < a.length; i++) a[i] += a[i - 3]; return a; };
  const toPoints = (flat, scale) => {
    const out = [];
    for (let i = 0; i + 2 < flat.length; i += 3) out.push(new THREE.Vector3(flat[i] * scale + 0.5, flat[i + 1] * scale + 0.5, flat[i + 2] * scale + 0.5));
    return out;
  };
  const points = (delta) => toPoints(undelta(delta), 1);
  const smoothPoints = (delta) => toPoints(undelta(delta), 0.01);

  // A polyline as a three.js curve, for a tube along the smoothed samples.
  class Polyline extends THREE.Curve {
    constructor(pts) { super(); this.pts = pts; }
    getPoint(u, target = new THREE.Vector3()) {
      const n = this.pts.length - 1;
      if (n <= 0) return target.copy(this.pts[0]);
      const x = Math.min(Math.max(u, 0), 1) * n;
      const i = Math.min(Math.floor(x), n - 1);
      return target.copy(this.pts[i]).lerp(this.pts[i + 1], x - i);
    }
  }

  // Merged obstacle faces, grouped by plane: face, plane, count, then count × (u0, v0, w, h);
  // face = 2 * axis + side.
  function obstacleMesh(quads) {
    const pos = [], nrm = [];
    for (let q = 0; q < quads.length; q += 3 + 4 * quads[q + 2]) {
      const face = quads[q], plane = quads[q + 1], count = quads[q + 2];
      const axis = face >> 1, side = face & 1;
      const ua = (axis + 1) % 3, va = (axis + 2) % 3;
      const corner = (u, v) => { const p = [0, 0, 0]; p[axis] = plane; p[ua] = u; p[va] = v; return p; };
      const n = [0, 0, 0]; n[axis] = side === 1 ? 1 : -1;
      for (let r = q + 3; r < q + 3 + 4 * count; r += 4) {
        const u0 = quads[r], v0 = quads[r + 1], u1 = u0 + quads[r + 2], v1 = v0 + quads[r + 3];
        const a = corner(u0, v0), b = corner(u1, v0), c = corner(u1, v1), d = corner(u0, v1);
        // (u, v) cyclic after the axis: a→b→c turns counter-clockwise seen from +axis.
        const tris = side === 1 ? [a, b, c, a, c, d] : [a, c, b, a, d, c];
        for (const p of tris) { pos.push(p[0], p[1], p[2]); nrm.push(n[0], n[1], n[2]); }
      }
    }
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.Float32BufferAttribute(pos, 3));
    g.setAttribute('normal', new THREE.Float32BufferAttribute(nrm, 3));
    const group = new THREE.Group();
    group.add(new THREE.Mesh(g, new THREE.MeshLambertMaterial({
      color: 0x8d96a8, transparent: true, opacity: 0.32, depthWrite: false, side: THREE.DoubleSide,
    })));
    group.add(new THREE.LineSegments(new THREE.EdgesGeometry(g, 30), new THREE.LineBasicMaterial({
      color: 0x5b6474, transparent: true, opacity: 0.45,
    })));
    return group;
  }

  function dispose(obj) {
    if (!obj) return;
    obj.traverse((o) => {
      if (o.geometry) o.geometry.dispose();
      if (o.material) o.material.dispose();
    });
    scene.remove(obj);
  }

  // ---- the static part of an instance: bounds, ground, obstacles, starts, targets ------
  function buildWorld(inst) {
    const [nx, ny, nz] = inst.dims;
    const g = new THREE.Group();
    const box = new THREE.LineSegments(new THREE.EdgesGeometry(new THREE.BoxGeometry(nx, ny, nz)),
      new THREE.LineBasicMaterial({ color: 0x9aa0aa }));
    box.position.set(nx / 2, ny / 2, nz / 2);
    g.add(box);
    const n = Math.max(nx, ny);
    const grid = new THREE.GridHelper(n, n, 0xc8ccd4, 0xdfe2e8);
    grid.rotation.x = Math.PI / 2;
    grid.position.set(n / 2, n / 2, 0);
    g.add(grid);
    const obstacles = obstacleMesh(inst.quads);
    obstacles.name = 'obstacles';
    g.add(obstacles);
    const r = routeRadius(inst);
    for (let i = 0; i < inst.starts.length / 3; i++) {
      const col = colour(i);
      const s = new THREE.Mesh(new THREE.SphereGeometry(2.2 * r, 16, 12), new THREE.MeshLambertMaterial({ color: col, transparent: true, opacity: 0.55 }));
      s.position.copy(centre(inst.starts, i));
      g.add(s);
      const t = new THREE.Mesh(new THREE.BoxGeometry(0.6, 0.6, 0.6), new THREE.MeshLambertMaterial({ color: col }));
      t.position.copy(centre(inst.targets, i));
      g.add(t);
    }
    if (inst.reference) {
      const ref = new THREE.Group();
      ref.name = 'reference';
      inst.reference.forEach((p, i) => {
        if (p.length < 6) return;
        const line = new THREE.Line(new THREE.BufferGeometry().setFromPoints(points(p)),
          new THREE.LineDashedMaterial({ color: colour(i), dashSize: 0.12, gapSize: 0.22, transparent: true, opacity: 0.8 }));
        line.computeLineDistances();
        ref.add(line);
      });
      g.add(ref);
    }
    return g;
  }

  const routeRadius = (inst) => Math.max(0.07, Math.max(...inst.dims) / 300);
  const colour = (i) => new THREE.Color(data.palette[i % data.palette.length]);

  // ---- one file's episode on the instance: routes, moving UAVs, collisions -------------
  function buildRoutes(inst, run) {
    const g = new THREE.Group();
    const raw = new THREE.Group(), smooth = new THREE.Group(), marks = new THREE.Group();
    raw.name = 'raw'; smooth.name = 'smooth'; marks.name = 'collisions';
    const uavs = [];
    if (!run) return { group: g, uavs, run };
    const r = routeRadius(inst);
    run.paths.forEach((p, i) => {
      const pts = points(p);
      if (pts.length === 0) return;
      const col = colour(i);
      if (pts.length > 1) {
        const line = new THREE.Line(new THREE.BufferGeometry().setFromPoints(pts),
          new THREE.LineDashedMaterial({ color: col, dashSize: 0.35, gapSize: 0.2 }));
        line.computeLineDistances();
        raw.add(line);
      }
      const sp = smoothPoints(run.smooth[i] || []);
      if (sp.length > 1) {
        const tube = new THREE.TubeGeometry(new Polyline(sp), Math.max(2 * sp.length, 8), r, 8, false);
        smooth.add(new THREE.Mesh(tube, new THREE.MeshLambertMaterial({ color: col })));
      }
      // The UAV at the slider's step: an opaque sphere, larger than its start's.
      const marker = new THREE.Mesh(new THREE.SphereGeometry(3.2 * r + 0.12, 20, 14),
        new THREE.MeshLambertMaterial({ color: col, emissive: col.clone().multiplyScalar(0.3) }));
      g.add(marker);
      uavs.push({ marker, pts });
    });
    // Collisions: a dark octahedron with a yellow outline, larger on larger maps.
    const cr = Math.max(0.75, Math.max(...inst.dims) / 30);
    for (const c of run.collisions) {
      const m = new THREE.Group();
      m.add(new THREE.Mesh(new THREE.OctahedronGeometry(cr), new THREE.MeshBasicMaterial({ color: 0x111111, transparent: true, opacity: 0.75 })));
      m.add(new THREE.LineSegments(new THREE.EdgesGeometry(new THREE.OctahedronGeometry(cr * 1.07)), new THREE.LineBasicMaterial({ color: 0xffc400 })));
      m.position.set(c.at[0] + 0.5, c.at[1] + 0.5, c.at[2] + 0.5);
      m.userData.t = c.t;
      marks.add(m);
    }
    g.add(raw, smooth, marks);
    return { group: g, uavs, run };
  }

  // ---- panel -------------------------------------------------------------------------
  function fileInfo(f) {
    const verdict = f.violation_count === 0 ? 'valid'
      : f.violation_count + ' violation(s): ' + f.violations.join('; ') + (f.violation_count > f.violations.length ? '; …' : '');
    return f.name + ' (' + f.algo + '): ' + f.episodes + ' episode(s) checked, ' + f.successes + ' success, ' +
      f.collisions + ' collision — ' + verdict;
  }

  function episodePanel(inst, run) {
    const ep = $('episode'), list = $('uavs'), cl = $('collisions');
    list.textContent = ''; cl.textContent = '';
    ep.classList.remove('bad');
    if (!run) {
      ep.textContent = 'this file has no episode on instance ' + inst.index;
      ep.classList.add('bad');
      return;
    }
    let text = 'instance ' + inst.index + ' (' + inst.dims.join('×') + ', ' + inst.obstacles + ' obstacle voxels): ' + run.outcome + ' in ' + run.steps + ' steps';
    if (run.claimed !== run.outcome) {
      text += ' — the file claims ' + run.claimed + ', the positions give ' + run.outcome;
      ep.classList.add('bad');
    }
    ep.textContent = text;
    run.paths.forEach((p, i) => {
      const li = document.createElement('li');
      const sw = document.createElement('span');
      sw.className = 'swatch';
      sw.style.background = data.palette[i % data.palette.length];
      li.appendChild(sw);
      const len = run.lengths[i] !== undefined ? run.lengths[i] : '?';
      li.appendChild(document.createTextNode('UAV ' + i + ': ' + len + ' voxels raw, ' + run.smooth_lengths[i] + ' smoothed'));
      list.appendChild(li);
    });
    for (const c of run.collisions) {
      const li = document.createElement('li');
      li.textContent = '✕ ' + c.text;
      li.title = 'go to step ' + c.t;
      li.addEventListener('click', () => { setPlaying(false); setTime(c.t); });
      cl.appendChild(li);
    }
  }

  // ---- state changes -------------------------------------------------------------------
  function frame(inst) {
    const key = inst.dims.join(',');
    if (state.dims === key) return;
    state.dims = key;
    const [nx, ny, nz] = inst.dims;
    const n = Math.max(nx, ny, nz);
    controls.target.set(nx / 2, ny / 2, nz / 3);
    camera.position.set(nx / 2 + 1.05 * n, ny / 2 - 1.45 * n, nz / 2 + 1.1 * n);
    camera.far = 20 * n;
    camera.updateProjectionMatrix();
    sun.position.set(nx / 2 + n, ny / 2 - 0.6 * n, 2 * n);
    controls.update();
  }

  function setInstance(k) {
    state.inst = k;
    const inst = data.instances[k];
    dispose(state.world);
    state.world = buildWorld(inst);
    scene.add(state.world);
    frame(inst);
    $('instance').value = String(k);
    setFile(state.file);
  }

  function setFile(f) {
    state.file = f;
    const inst = data.instances[state.inst];
    const run = inst.runs[f] || null;
    if (state.routes) dispose(state.routes.group);
    state.routes = buildRoutes(inst, run);
    scene.add(state.routes.group);
    $('file').value = String(f);
    $('file-info').textContent = data.files.length ? fileInfo(data.files[f]) : '';
    $('file-info').classList.toggle('bad', data.files.length > 0 && data.files[f].violation_count > 0);
    const steps = run ? run.steps : 0;
    $('time').max = String(Math.max(steps, 1));
    episodePanel(inst, run);
    applyVisibility();
    setTime(Math.min(state.t, steps));
  }

  function setTime(t) {
    const r = state.routes;
    const steps = r && r.run ? r.run.steps : 0;
    state.t = Math.min(Math.max(t, 0), Math.max(steps, 0));
    $('time').value = String(state.t);
    const k = Math.floor(state.t + 1e-9);
    $('step').textContent = 'step ' + k + ' / ' + steps;
    if (!r) return;
    for (const u of r.uavs) {
      const n = u.pts.length;
      const i = Math.min(k, n - 1), j = Math.min(k + 1, n - 1);
      u.marker.position.copy(u.pts[i]).lerp(u.pts[j], Math.min(state.t - k, 1));
    }
    const marks = r.group.getObjectByName('collisions');
    if (marks) for (const m of marks.children) m.scale.setScalar(k >= m.userData.t ? 1.25 : 0.8);
  }

  function applyVisibility() {
    const s = show();
    const set = (root, name, v) => { const o = root && root.getObjectByName(name); if (o) o.visible = v; };
    set(state.world, 'obstacles', s.obstacles);
    set(state.world, 'reference', s.ref);
    if (state.routes) {
      set(state.routes.group, 'raw', s.raw);
      set(state.routes.group, 'smooth', s.smooth);
      set(state.routes.group, 'collisions', s.collisions);
    }
  }

  function setPlaying(p) {
    const steps = state.routes && state.routes.run ? state.routes.run.steps : 0;
    if (p && state.t >= steps) setTime(0);
    state.playing = p;
    state.last = null;
    $('play').textContent = p ? 'pause' : 'play';
  }

  // ---- wiring --------------------------------------------------------------------------
  $('title').textContent = data.title;
  document.title = 'pgl-qmix view: ' + data.title;
  $('credits').textContent = 'drawn with three.js r' + THREE.REVISION + ' (MIT), embedded in this page';
  data.instances.forEach((inst, k) => {
    const o = document.createElement('option');
    o.value = String(k);
    o.textContent = 'instance ' + inst.index;
    $('instance').appendChild(o);
  });
  data.files.forEach((f, i) => {
    const o = document.createElement('option');
    o.value = String(i);
    o.textContent = f.name + ' (' + f.algo + ')';
    $('file').appendChild(o);
  });
  if (!data.instances.length || !data.instances[0].reference) $('ref-toggle').hidden = true;
  $('instance').addEventListener('change', (e) => setInstance(Number(e.target.value)));
  $('file').addEventListener('change', (e) => setFile(Number(e.target.value)));
  for (const id of ['show-obstacles', 'show-raw', 'show-smooth', 'show-ref', 'show-collisions']) {
    $(id).addEventListener('change', applyVisibility);
  }
  $('time').addEventListener('input', (e) => { setPlaying(false); setTime(Number(e.target.value)); });
  $('play').addEventListener('click', () => setPlaying(!state.playing));
  window.addEventListener('keydown', (e) => {
    if (e.target.tagName === 'SELECT' || e.target.tagName === 'INPUT' && e.target.type !== 'range' && e.target.type !== 'checkbox') return;
    const n = data.instances.length;
    if (e.key === ' ') { setPlaying(!state.playing); e.preventDefault(); }
    else if (e.key === 'ArrowRight') { setPlaying(false); setTime(Math.floor(state.t) + 1); e.preventDefault(); }
    else if (e.key === 'ArrowLeft') { setPlaying(false); setTime(Math.ceil(state.t) - 1); e.preventDefault(); }
    else if (e.key === 'ArrowDown' && n) { setInstance((state.inst + 1) % n); e.preventDefault(); }
    else if (e.key === 'ArrowUp' && n) { setInstance((state.inst + n - 1) % n); e.preventDefault(); }
  });

  function resize() {
    const w = window.innerWidth, h = window.innerHeight;
    renderer.setSize(w, h, false);
    camera.aspect = w / Math.max(h, 1);
    camera.updateProjectionMatrix();
  }
  window.addEventListener('resize', resize);
  resize();

  function loop(now) {
    if (state.playing) {
      if (state.last !== null) {
        const steps = state.routes && state.routes.run ? state.routes.run.steps : 0;
        setTime(state.t + (now - state.last) / 1000 * Number($('speed').value));
        if (state.t >= steps) setPlaying(false);
      }
      state.last = now;
    }
    controls.update();
    renderer.render(scene, camera);
    window.pglViewFrames = (window.pglViewFrames || 0) + 1;
    requestAnimationFrame(loop);
  }

  if (!data.instances.length) { fail('the page holds no instance'); return; }
  setInstance(0);
  // For scripted checks (scripts/browser_check.sh): the state and the setters.
  window.pglView = { data, state, setInstance, setFile, setTime, setPlaying };
  requestAnimationFrame(loop);
})();
